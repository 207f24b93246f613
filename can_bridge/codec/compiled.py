"""Per-message fast paths compiled from cantools' definitions of the DBC at load time.

For each DBC message, ``CompiledMessage`` reads every signal's start bit, length, byte order,
signedness, scale, offset and [min, max] from cantools' ``Message``/``Signal`` objects and
generates (once, with ``exec``) straight-line Python functions for that message:

- ``encode(*values, counter)`` -> payload bytes with the E2E Profile 2 CRC in byte 0: the range
  check, cantools' own physical -> raw conversion (``round((v - offset) / scale)``), the bit
  packing as shifts and masks of one integer, and an unrolled table-driven CRC (``crc.py``);
- ``unpack(payload)`` -> (counter, physical values): cantools' raw -> physical
  (``raw * scale + offset``) after shifts, masks and sign extension;
- ``in_range(*values)``: the decode range check, only for signals whose raw range reaches
  outside their DBC [min, max] (decided from the DBC at compile time);
- ``decode(payload)`` -> (counter, signals by name), or None if out of range: the receiver's
  unpack, range check and signal dict in one call;
- ``quantize(*values)``: ``unpack(encode(values))`` without building bytes.

Nothing is written by hand: a change to the DBC changes the generated code with no code
change. The operations are cantools' own, in the same order on the same float constants
(``repr`` round-trips), so results are bit-identical to ``Message.encode``/``decode`` (tested
with hypothesis against cantools on every message). A message the fast path does not cover
(float signals, multiplexing, containers) falls back to cantools' own encode/decode.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cantools
from cantools.database.conversion import (
    BaseConversion,
    IdentityConversion,
    LinearConversion,
    LinearIntegerConversion,
)

from can_bridge.codec import crc as crc8
from can_bridge.codec.schema import COUNTER_SUFFIX, CRC_SUFFIX, RANGE_SLACK

Message = cantools.database.can.Message
Signal = cantools.database.can.Signal


@dataclass(frozen=True, slots=True)
class SignalLayout:
    """One signal as the compiled code sees it, all of it read from the DBC."""

    name: str
    length: int
    signed: bool
    big_endian: bool
    shift: int
    """Bit position of the LSB in int.from_bytes(payload, 'little') (or 'big' if big_endian)."""
    scale: float
    offset: float
    conversion: str
    """'identity', 'linear' or 'linear_int' (cantools' conversion classes)."""
    minimum: float | None
    maximum: float | None
    low: float
    """Lowest physical value accepted (DBC minimum minus cantools' slack, -inf if none)."""
    high: float
    unit: str
    choices: frozenset[int] = frozenset()
    """Raw values of the signal's VAL_ table: cantools skips the range check for them."""

    @property
    def raw_min(self) -> int:
        return -(1 << (self.length - 1)) if self.signed else 0

    @property
    def raw_max(self) -> int:
        return (1 << (self.length - 1)) - 1 if self.signed else (1 << self.length) - 1

    def little_mask(self, length_bytes: int) -> int:
        """The bits of the signal in int.from_bytes(payload, 'little')."""
        mask = ((1 << self.length) - 1) << self.shift
        if self.big_endian:
            mask = int.from_bytes(mask.to_bytes(length_bytes, "big"), "little")
        return mask


def _conversion(signal: Signal) -> BaseConversion:
    """The numeric conversion cantools applies (choices only name raw values; decode_choices
    is off throughout the bench)."""
    return BaseConversion.factory(
        scale=signal.scale, offset=signal.offset, choices=None, is_float=signal.is_float
    )


def signal_layout(signal: Signal, length_bytes: int) -> SignalLayout:
    """The layout of ``signal`` in a payload of ``length_bytes`` bytes."""
    conversion = _conversion(signal)
    if isinstance(conversion, IdentityConversion):
        kind = "identity"
    elif isinstance(conversion, LinearIntegerConversion):
        kind = "linear_int"
    elif isinstance(conversion, LinearConversion):
        kind = "linear"
    else:  # pragma: no cover - factory returns one of the three without choices
        raise ValueError(f"signal {signal.name}: unsupported conversion {conversion!r}")
    if signal.byte_order == "big_endian":
        sequential_start = 8 * (signal.start // 8) + (7 - signal.start % 8)
        shift = 8 * length_bytes - (sequential_start + signal.length)
        big_endian = True
    else:
        shift, big_endian = signal.start, False
    slack = abs(conversion.scale) * RANGE_SLACK
    return SignalLayout(
        name=signal.name,
        length=signal.length,
        signed=signal.is_signed,
        big_endian=big_endian,
        shift=shift,
        scale=conversion.scale,
        offset=conversion.offset,
        conversion=kind,
        minimum=signal.minimum,
        maximum=signal.maximum,
        low=-math.inf if signal.minimum is None else signal.minimum - slack,
        high=math.inf if signal.maximum is None else signal.maximum + slack,
        unit=signal.unit or "",
        choices=frozenset(int(raw) for raw in (signal.choices or {})),
    )


def fast_path_supported(message: Message) -> bool:
    """Whether ``CompiledMessage`` generates code for ``message`` (else cantools is used)."""
    return not (
        message.is_container
        or message.is_multiplexed()
        or any(signal.is_float for signal in message.signals)
    )


def _to_phys(layout: SignalLayout, raw: int) -> float:
    """cantools' raw -> physical (``raw_to_scaled``), evaluated at compile time."""
    if layout.conversion == "identity":
        return raw
    return raw * layout.scale + layout.offset


def _to_raw(layout: SignalLayout, value: float) -> int:
    """cantools' physical -> raw (``numeric_scaled_to_raw``), evaluated at compile time."""
    converter = BaseConversion.factory(scale=layout.scale, offset=layout.offset)
    return int(converter.numeric_scaled_to_raw(value))


def needs_decode_range_check(layout: SignalLayout) -> bool:
    """Whether some raw value of the signal decodes outside its accepted [low, high]."""
    ends = (_to_phys(layout, layout.raw_min), _to_phys(layout, layout.raw_max))
    return not all(layout.low <= end <= layout.high for end in ends)


def needs_raw_check(layout: SignalLayout) -> bool:
    """Whether a physical value inside [low, high] can round to a raw value beyond the bits."""
    if math.isinf(layout.low) or math.isinf(layout.high):
        return True
    raws = (_to_raw(layout, layout.low), _to_raw(layout, layout.high))
    return not all(layout.raw_min <= raw <= layout.raw_max for raw in raws)


def _lit(value: float) -> str:
    """A Python literal of ``value`` that evaluates to the identical object value."""
    text = repr(value)
    if isinstance(value, float) and float(text) != value:  # pragma: no cover - repr round-trips
        raise ValueError(f"cannot write {value!r} exactly")
    return text


def _raw_expression(layout: SignalLayout, var: str) -> str:
    """Source of cantools' physical -> raw for ``var``."""
    if layout.conversion == "identity":
        return f"round({var})"
    if layout.conversion == "linear":
        return f"round(({var} - {_lit(layout.offset)}) / {_lit(layout.scale)})"
    return f"_linear_int_raw[{layout.name!r}]({var})"  # cantools' divmod path, rare


def _accepts_expression(layout: SignalLayout, var: str) -> str:
    """Source of cantools' range check of ``var`` (its ``assert_signals_encodable``)."""
    test = f"{_lit(layout.low)} <= {var} <= {_lit(layout.high)}"
    if layout.choices:
        test = f"({test} or {_raw_expression(layout, var)} in {sorted(layout.choices)!r})"
    return test


def accepts(layout: SignalLayout, value: float) -> bool:
    """cantools' range check of one physical value (slack, and VAL_ table raw values)."""
    if layout.low <= value <= layout.high:
        return True
    if not layout.choices or not math.isfinite(value):
        return False
    return _to_raw(layout, value) in layout.choices


def _phys_expression(layout: SignalLayout, var: str) -> str:
    """Source of cantools' raw -> physical for ``var``."""
    if layout.conversion == "identity":
        return var
    return f"{var} * {_lit(layout.scale)} + {_lit(layout.offset)}"


class CompiledMessage:
    """Fast encode/decode of one DBC message with E2E Profile 2 (see the module docstring).

    ``data_signals`` are the message's signals without CRC and counter, in DBC order; every
    function takes and returns values in that order.
    """

    __slots__ = ("counter_name", "crc", "crc_name", "data_id", "data_layouts", "data_signals",
                 "decode", "encode", "fast", "frame_id", "in_range", "layouts", "length",
                 "limits", "message", "name", "quantize", "source", "unpack")  # fmt: skip

    def __init__(self, message: Message, data_id: int) -> None:
        crc8.check_data_id(data_id)
        self.message = message
        self.name = message.name
        self.frame_id = message.frame_id
        self.length = message.length
        self.data_id = data_id
        self.crc_name = message.name + CRC_SUFFIX
        self.counter_name = message.name + COUNTER_SUFFIX
        names = [signal.name for signal in message.signals]
        if self.crc_name not in names or self.counter_name not in names:
            raise ValueError(f"DBC message {message.name} lacks {self.crc_name} / "
                             f"{self.counter_name}")  # fmt: skip
        self.layouts = {s.name: signal_layout(s, self.length) for s in message.signals}
        self._check_e2e_layout()
        self.data_signals: tuple[str, ...] = tuple(
            name for name in names if name not in (self.crc_name, self.counter_name)
        )
        self.data_layouts = tuple(self.layouts[name] for name in self.data_signals)
        self.limits: dict[str, tuple[float, float]] = {
            layout.name: (
                -math.inf if layout.minimum is None else layout.minimum,
                math.inf if layout.maximum is None else layout.maximum,
            )
            for layout in self.layouts.values()
        }
        self.fast = fast_path_supported(message)
        self.crc: Callable[[bytes], int] = crc8.unrolled_profile2_crc(self.length, data_id)
        self.encode: Callable[..., bytes]
        self.unpack: Callable[[bytes], tuple[int, tuple[float, ...]]]
        self.decode: Callable[[bytes], tuple[int, dict[str, float]] | None]
        """(counter, signals by name) of a payload, None if a value is outside its range."""
        self.in_range: Callable[..., bool]
        self.quantize: Callable[..., tuple[float, ...]]
        if self.fast:
            self._generate()
        else:
            self._fall_back_to_cantools()

    # --- checks of the DBC ------------------------------------------------------------------

    def _check_e2e_layout(self) -> None:
        """Profile 2: CRC is byte 0, the counter the low nibble of byte 1, both unscaled."""
        for name, mask in ((self.crc_name, 0xFF), (self.counter_name, 0x0F00)):
            layout = self.layouts[name]
            if layout.little_mask(self.length) != mask or layout.conversion != "identity":
                raise ValueError(f"DBC signal {self.name}.{name} is not where E2E Profile 2 "
                                 "puts it (CRC: byte 0; counter: bits 0-3 of byte 1, scale 1)")
            if needs_decode_range_check(layout) or layout.signed:
                raise ValueError(f"DBC signal {self.name}.{name}: its range must cover its bits")

    def range_error(self, values: tuple[float, ...]) -> ValueError:
        """The encode error naming the first data signal outside its DBC range."""
        for layout, value in zip(self.data_layouts, values, strict=True):
            if not accepts(layout, value):
                return ValueError(
                    f"cannot encode {self.name}: {layout.name} = {value} is outside "
                    f"[{layout.minimum}, {layout.maximum}] {layout.unit}".rstrip()
                )
        return ValueError(f"cannot encode {self.name}: no value is out of range")  # unreachable

    def range_detail(self, values: tuple[float, ...]) -> str:
        """One-line detail of a RANGE rejection: the first signal outside its range."""
        for layout, value in zip(self.data_layouts, values, strict=True):
            if not accepts(layout, value):
                return (f"{self.name}.{layout.name} = {value} {layout.unit}".rstrip()
                        + f" is outside [{layout.minimum}, {layout.maximum}]")  # fmt: skip
        return f"{self.name}: in range"

    def _bits_error(self, index: int, value: float, raw: int) -> ValueError:
        layout = self.data_layouts[index]
        return ValueError(f"cannot encode {self.name}: {layout.name} = {value} is raw {raw}, "
                          f"beyond its {layout.length} bits")  # fmt: skip

    # --- code generation --------------------------------------------------------------------

    def _generate(self) -> None:
        layouts = self.data_layouts
        args = [f"v{i}" for i in range(len(layouts))]
        checked = [(i, lay) for i, lay in enumerate(layouts) if not (
            math.isinf(lay.low) and math.isinf(lay.high))]  # fmt: skip
        range_test = " and ".join(_accepts_expression(lay, f"v{i}") for i, lay in checked) or "True"
        values_tuple = "(" + "".join(f"{a}, " for a in args) + ")"
        raws: list[str] = []
        for i, lay in enumerate(layouts):
            raws.append(f"    r{i} = {_raw_expression(lay, f'v{i}')}")
            if needs_raw_check(lay):
                raws.append(f"    if not {lay.raw_min} <= r{i} <= {lay.raw_max}: "
                            f"raise _bits_error({i}, v{i}, r{i})")  # fmt: skip
        counter = self.layouts[self.counter_name]
        little = [f"((r{i} & {(1 << lay.length) - 1}) << {lay.shift})"
                  for i, lay in enumerate(layouts) if not lay.big_endian]  # fmt: skip
        little.insert(0, f"(c << {counter.shift})")
        big = [f"((r{i} & {(1 << lay.length) - 1}) << {lay.shift})"
               for i, lay in enumerate(layouts) if lay.big_endian]  # fmt: skip
        n = self.length
        pack = " | ".join(little)
        if big:
            pack += f" | int.from_bytes(({' | '.join(big)}).to_bytes({n}, 'big'), 'little')"
        source = [
            f"def encode({', '.join([*args, 'c'])}):",
            f"    if not ({range_test}):",
            f"        raise _range_error({values_tuple})",
            *raws,
            f"    x = {pack}",
            f"    return (x | _crc(x.to_bytes({n}, 'little'))).to_bytes({n}, 'little')",
            "",
        ]
        unpack = ["def unpack(p):", "    x = int.from_bytes(p, 'little')"]
        if big:
            unpack.append("    xb = int.from_bytes(p, 'big')")
        for i, lay in enumerate(layouts):
            source_int = "xb" if lay.big_endian else "x"
            unpack.append(f"    r{i} = ({source_int} >> {lay.shift}) & {(1 << lay.length) - 1}")
            if lay.signed:
                unpack.append(f"    r{i} -= (r{i} & {1 << (lay.length - 1)}) << 1")
        phys = "(" + "".join(f"{_phys_expression(lay, f'r{i}')}, "
                             for i, lay in enumerate(layouts)) + ")"  # fmt: skip
        unpack.append(f"    return (x >> {counter.shift}) & {(1 << counter.length) - 1}, {phys}")
        source += [*unpack, ""]
        decode_checked = [(i, lay) for i, lay in enumerate(layouts)
                          if needs_decode_range_check(lay)]  # fmt: skip
        decode_test = " and ".join(
            _accepts_expression(lay, f"v{i}") for i, lay in decode_checked) or "True"
        source += [f"def in_range({', '.join(args)}):", f"    return {decode_test}", ""]
        decode = [*unpack[:-1]]
        decode += [f"    v{i} = {_phys_expression(lay, f'r{i}')}" for i, lay in enumerate(layouts)]
        decode += [f"    if not ({decode_test}): return None"]
        items = ", ".join(f"{lay.name!r}: v{i}" for i, lay in enumerate(layouts))
        decode += [f"    return (x >> {counter.shift}) & {(1 << counter.length) - 1}, {{{items}}}"]
        source += [*[line.replace("def unpack(p):", "def decode(p):") for line in decode], ""]
        source += [
            f"def quantize({', '.join(args)}):",
            f"    if not ({range_test}):",
            f"        raise _range_error({values_tuple})",
            *raws,
            f"    return {phys}",
            "",
        ]
        namespace: dict[str, object] = {
            "_crc": self.crc,
            "_range_error": self.range_error,
            "_bits_error": self._bits_error,
            "_linear_int_raw": {
                lay.name: BaseConversion.factory(lay.scale, lay.offset).numeric_scaled_to_raw
                for lay in layouts if lay.conversion == "linear_int"
            },
        }
        self.source = "\n".join(source)
        exec(compile(self.source, f"<compiled DBC message {self.name}>", "exec"), namespace)
        self.encode = namespace["encode"]  # type: ignore[assignment]
        self.decode = namespace["decode"]  # type: ignore[assignment]
        self.unpack = namespace["unpack"]  # type: ignore[assignment]
        self.in_range = namespace["in_range"]  # type: ignore[assignment]
        self.quantize = namespace["quantize"]  # type: ignore[assignment]

    def _fall_back_to_cantools(self) -> None:
        """cantools' own encode/decode for a message the generator does not cover."""
        message, names, layouts = self.message, self.data_signals, self.data_layouts
        crc_name, counter_name, crc, n = self.crc_name, self.counter_name, self.crc, self.length

        def encode(*args: float) -> bytes:
            *values, counter = args
            if not all(accepts(lay, v) for lay, v in zip(layouts, values, strict=True)):
                raise self.range_error(tuple(values))
            data = {crc_name: 0, counter_name: counter, **dict(zip(names, values, strict=True))}
            try:
                payload = message.encode(data, strict=False)
            except (cantools.database.EncodeError, OverflowError, ValueError) as error:
                raise ValueError(f"cannot encode {message.name}: {error}") from None
            return bytes([crc(payload)]) + payload[1:n]

        def unpack(payload: bytes) -> tuple[int, tuple[float, ...]]:
            decoded = message.decode(payload, decode_choices=False, scaling=True)
            return int(decoded[counter_name]), tuple(decoded[name] for name in names)

        def in_range(*values: float) -> bool:
            return all(accepts(lay, v) for lay, v in zip(layouts, values, strict=True))

        def quantize(*values: float) -> tuple[float, ...]:
            return unpack(encode(*values, 0))[1]

        def decode(payload: bytes) -> tuple[int, dict[str, float]] | None:
            counter, values = unpack(payload)
            if not in_range(*values):
                return None
            return counter, dict(zip(names, values, strict=True))

        self.source = "<cantools>"
        self.encode, self.unpack, self.in_range, self.quantize = encode, unpack, in_range, quantize
        self.decode = decode
