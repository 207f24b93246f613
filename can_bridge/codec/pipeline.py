"""The frame codec of the bench: domain samples <-> E2E-protected classic CAN frames.

Every layout and scale factor comes from ``dbc/canloop.dbc`` through cantools' definitions,
compiled per message at load time (``compiled.py``); this module maps the domain types of
``core.types`` to DBC signals (``schema.SIGNAL_MAP``) and runs the checks. One sample k
is several frames that all carry alive counter k mod 16; ``SampleAssembler`` hands out a sample
only when all of its frames with one counter arrived.

Receive pipeline of ``Codec.decode`` (first failing step names the rejection)::

    frame format (classic, data, 11-bit) -> known id -> DLC = DBC length -> Profile 2 CRC
    -> every signal within its DBC [min, max] -> [SecOC: MAC and freshness, ``secoc.py``]
    -> alive counter (``e2e.CounterTracker``, stateful, last)

Only a frame that passed every stateless check (and, with an authenticator, its MAC and
freshness) reaches the counter state machine, so corrupt, out-of-range, forged or replayed
frames never move it.

Encoding never wraps an integer silently: a value outside its signal's DBC range raises
ValueError, unless the caller asks for ``saturate=True`` (clamp to the DBC range). The one
deliberate normalisation is of orientations (yaw, heading error): one outside its DBC range
(about [-pi, pi]) is wrapped onto [-pi, pi] first, which is the identity on the circle.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Mapping
from functools import lru_cache

import can
import cantools
from cantools.database.can import Database

from can_bridge.codec import e2e
from can_bridge.codec.compiled import CompiledMessage
from can_bridge.codec.frame import new_frame
from can_bridge.codec.kinds import Irregular, KindCodec
from can_bridge.codec.rejections import Rejection, RejectionCounter, RejectReason
from can_bridge.codec.schema import (
    DIAGNOSTIC_DEFAULTS,
    INTEGER_FIELDS,
    ORIENTATION_FIELDS,
    SIGNAL_MAP,
    BenchState,
    CommandSample,
    ControlMode,
    Decoded,
    RunState,
    SampleKind,
    SampleValue,
    Skipped,
    sample_counter,
)
from can_bridge.codec.secoc import Authenticator, SecuredLayout, secured_layouts
from core.types import Command, ReferenceSample, VehiclePose
from dbc import e2e_data_id, load_database

_TWO_PI = 2.0 * math.pi
_OK = e2e.CounterStatus.OK
_isfinite = math.isfinite


@lru_cache(maxsize=1)
def _project_database() -> Database:
    """The project DBC, loaded once per process and shared by every default Codec."""
    return load_database()


@lru_cache(maxsize=8)
def _compile(db: Database) -> dict[str, CompiledMessage]:
    """Every message of ``db`` compiled (cached per database object: compile once)."""
    compiled = {}
    for message in db.messages:
        data_id = e2e_data_id(message)
        if data_id is None:
            raise ValueError(f"DBC message {message.name} has no E2EDataID attribute")
        if message.is_extended_frame or message.is_fd:
            raise ValueError(f"DBC message {message.name} is not a classic 11-bit frame")
        compiled[message.name] = CompiledMessage(message, data_id)
    return compiled


class _Static:
    """Everything a Codec derives from its database alone, built (and code generated) once
    per database and shared by every Codec of it."""

    def __init__(self, db: Database) -> None:
        self.by_name = _compile(db)
        self.by_id = {spec.frame_id: spec for spec in self.by_name.values()}
        self.kind_of: dict[str, SampleKind] = {}
        self.messages_of: dict[SampleKind, tuple[str, ...]] = {}
        for kind, fields in SIGNAL_MAP.items():
            for message_name, signal_name in fields.values():
                spec = self.by_name.get(message_name)
                if spec is None or signal_name not in spec.data_signals:
                    raise ValueError(f"DBC lacks signal {message_name}.{signal_name} ({kind})")
                self.kind_of[message_name] = kind
            self.messages_of[kind] = tuple(dict.fromkeys(m for m, _ in fields.values()))
        self.plans = {
            kind: tuple(_MessagePlan(kind, self.by_name[name]) for name in names)
            for kind, names in self.messages_of.items()
        }
        self.kinds = {kind: KindCodec(kind, tuple(plan.compiled for plan in self.plans[kind]))
                      for kind in SIGNAL_MAP}  # fmt: skip
        self.field_of = {
            kind: tuple(
                (field, plan_index, plan.compiled.data_signals.index(signal))
                for field, (message, signal) in SIGNAL_MAP[kind].items()
                for plan_index, plan in enumerate(self.plans[kind])
                if plan.compiled.name == message
            )
            for kind in SIGNAL_MAP
        }
        self.secured = secured_layouts(db, self.by_name)
        self.auth_by_id = {layout.pdu.frame_id: layout for layout in self.secured.values()}
        self.secured_ids = {self.by_name[name].frame_id: layout
                            for name, layout in self.secured.items()}  # fmt: skip


@lru_cache(maxsize=8)
def _static(db: Database) -> _Static:
    return _Static(db)


def _finite(name: str, value: float) -> float:
    """``value`` if it is a finite real number, else ValueError naming ``name``."""
    try:
        finite = _isfinite(value)
    except TypeError:
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not finite or value.__class__ is bool:
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return value


class _FieldPlan:
    """How one domain field becomes one signal value: checks, wrap, integer test, clamp."""

    __slots__ = ("high", "integer", "label", "low", "name", "orientation")

    def __init__(self, kind: SampleKind, name: str, limits: tuple[float, float]) -> None:
        self.name = name
        self.label = f"{kind}.{name}"
        self.orientation = (kind, name) in ORIENTATION_FIELDS
        self.integer = (kind, name) in INTEGER_FIELDS
        self.low, self.high = limits

    def value(self, value: float, saturate: bool) -> float:
        try:
            finite = _isfinite(value)
        except TypeError:
            raise ValueError(f"{self.label} must be a number, got {value!r}") from None
        if not finite or value.__class__ is bool:
            raise ValueError(f"{self.label} must be a finite number, got {value!r}")
        if self.orientation:
            if not self.low <= value <= self.high:  # inside: already on the circle
                value = math.remainder(value, _TWO_PI)
        elif self.integer:
            if value != int(value):
                raise ValueError(f"{self.label} must be an integer, got {value!r}")
            value = int(value)
        if saturate:
            value = min(max(value, self.low), self.high)
        return value


class _MessagePlan:
    """The fields of one sample kind that fill one message, in the message's signal order."""

    __slots__ = ("compiled", "fields", "missing")

    def __init__(self, kind: SampleKind, compiled: CompiledMessage) -> None:
        self.compiled = compiled
        by_signal = {signal: field for field, (message, signal) in SIGNAL_MAP[kind].items()
                     if message == compiled.name}  # fmt: skip
        self.missing = [name for name in compiled.data_signals if name not in by_signal]
        self.fields = tuple(
            _FieldPlan(kind, by_signal[name], compiled.limits[name])
            for name in compiled.data_signals if name in by_signal
        )


class Codec:
    """Encode domain samples to E2E-protected frames and decode/check received frames.

    db: a cantools CAN database (default: the project DBC, loaded strict); every message needs
    ``M_CRC`` / ``M_Counter`` signals and an ``E2EDataID`` attribute.
    max_delta_counter: largest accepted alive-counter step (1: no frame may be lost).
    sync_frames: frames that must continue a wrong-sequence frame before the receiver
    resynchronises to them (``e2e.CounterTracker``).
    authenticator: SecOC key and freshness state (``secoc.Authenticator``); with it the
    secured messages (those with an authenticator PDU in the DBC) are sent with their
    authenticator PDU (``secure``) and accepted only with a valid MAC and fresh freshness.
    ``decode`` is stateful (counter tracking, ``rejections``, ``accepted``); encoding and
    ``quantize_*`` are not.
    """

    def __init__(
        self,
        db: Database | None = None,
        *,
        max_delta_counter: int = 1,
        sync_frames: int = e2e.DEFAULT_SYNC_FRAMES,
        authenticator: Authenticator | None = None,
    ) -> None:
        self.db = db if db is not None else _project_database()
        static = _static(self.db)
        self._by_name, self._by_id = static.by_name, static.by_id
        self._kind_of, self._messages_of = static.kind_of, static.messages_of
        self._plans, self._kinds, self._field_of = static.plans, static.kinds, static.field_of
        self.secured: dict[str, SecuredLayout] = static.secured
        """Secured message name -> its authenticator PDU layout (from the DBC)."""
        self._auth_by_id, self._secured_ids = static.auth_by_id, static.secured_ids
        self._secoc_ids = frozenset(self._auth_by_id) | (
            frozenset(self._secured_ids) if authenticator is not None else frozenset())
        """Frames the SecOC step must see: every authenticator PDU; the secured frames only
        with a key (without one they decode like any other). The key is fixed at creation."""
        self.authenticator = authenticator
        self._held: dict[int, tuple[bytes, int, dict[str, float], can.Message]] = {}
        self.tracker = e2e.CounterTracker(max_delta_counter, sync_frames)
        self.rejections = RejectionCounter()
        self.accepted: Counter[str] = Counter()
        self.skipped: Counter[str] = Counter()
        """Frames decoded to ``Skipped``, by message name (held secured frames, unverified
        authenticator PDUs)."""

    # --- DBC look-ups -----------------------------------------------------------------------

    def message(self, name: str) -> cantools.database.can.Message:
        """The cantools message ``name``; ValueError if the DBC has none."""
        return self._spec(name).message

    def compiled(self, name: str) -> CompiledMessage:
        """The compiled fast path of message ``name``; ValueError if the DBC has none."""
        return self._spec(name)

    def messages_of(self, kind: SampleKind) -> tuple[str, ...]:
        """Names of the messages that make up one sample of ``kind``, in DBC order."""
        return self._messages_of[kind]

    def kind_of(self, message_name: str) -> SampleKind | None:
        """The sample kind message ``message_name`` belongs to (None if it belongs to none)."""
        return self._kind_of.get(message_name)

    def _spec(self, name: str) -> CompiledMessage:
        spec = self._by_name.get(name)
        if spec is None:
            raise ValueError(f"unknown DBC message {name!r}")
        return spec

    # --- encoding ---------------------------------------------------------------------------

    def clamp(self, message_name: str, signals: Mapping[str, float]) -> dict[str, float]:
        """``signals`` of ``message_name`` clamped to their DBC [min, max] (for saturation)."""
        limits = self._spec(message_name).limits
        clamped: dict[str, float] = {}
        for name, value in signals.items():
            if name not in limits:
                raise ValueError(f"cannot encode {message_name}: unknown signal {name!r}")
            lowest, highest = limits[name]
            clamped[name] = min(max(_finite(f"{message_name}.{name}", value), lowest), highest)
        return clamped

    def encode_signals(
        self,
        message_name: str,
        signals: Mapping[str, float],
        counter: int,
        *,
        saturate: bool = False,
        timestamp: float = 0.0,
    ) -> can.Message:
        """One E2E-protected frame of ``message_name`` from physical data-signal values.

        Raises ValueError for a missing/unknown signal, a non-finite value, or (unless
        ``saturate``) a value outside its DBC range.
        """
        spec = self._spec(message_name)
        for name, value in signals.items():
            _finite(f"{message_name}.{name}", value)
        _check_counter(counter)
        if saturate:
            signals = self.clamp(message_name, signals)
        layouts = spec.layouts
        if any(name not in layouts for name in signals):
            unknown = sorted(set(signals) - set(layouts))
            raise ValueError(f"cannot encode {message_name}: unknown signals {unknown}")
        try:
            values = [signals[name] for name in spec.data_signals]
        except KeyError as missing:
            raise ValueError(f"cannot encode {message_name}: signal {missing.args[0]!r} "
                             "missing") from None  # fmt: skip
        return self._frame(spec, spec.encode(*values, counter), timestamp)

    @staticmethod
    def _frame(spec: CompiledMessage, payload: bytes, timestamp: float = 0.0) -> can.Message:
        return new_frame(spec.frame_id, spec.length, payload, timestamp)

    def _values(self, kind: SampleKind, values: Mapping[str, float],
                saturate: bool) -> list[tuple[CompiledMessage, list[float]]]:  # fmt: skip
        """Per message of ``kind``: its data-signal values from the domain ``values``."""
        out = []
        for plan in self._plans[kind]:
            if plan.missing:
                raise ValueError(f"cannot encode {plan.compiled.name}: signal "
                                 f"{plan.missing[0]!r} missing")  # fmt: skip
            row = []
            for field in plan.fields:
                if field.name not in values:
                    raise ValueError(f"{kind} sample lacks {field.name!r}")
                row.append(field.value(values[field.name], saturate))
            out.append((plan.compiled, row))
        return out

    def _encode_kind(
        self, kind: SampleKind, values: Mapping[str, float], counter: int, saturate: bool
    ) -> list[can.Message]:
        """The general path: every field checked by ``_FieldPlan`` (errors name the field)."""
        _check_counter(counter)
        if kind is SampleKind.DIAGNOSTICS:
            values = {**DIAGNOSTIC_DEFAULTS, **values}
        return [self._frame(spec, spec.encode(*row, counter))
                for spec, row in self._values(kind, values, saturate)]  # fmt: skip

    def _encode_fast(self, kind: SampleKind, source: object, counter: int,
                     saturate: bool) -> list[can.Message]:  # fmt: skip
        """The generated path (``kinds.KindCodec``); the general one for irregular input."""
        _check_counter(counter)
        kind_codec = self._kinds[kind]
        try:
            if saturate:
                return kind_codec.encode_saturated(source, counter)
            return kind_codec.encode(source, counter)
        except (Irregular, KeyError):
            values = _fields(source) if kind in _OBJECT_KINDS else source  # type: ignore
            return self._encode_kind(kind, values, counter, saturate)  # type: ignore[arg-type]

    def encode_pose(
        self, pose: VehiclePose, counter: int, *, saturate: bool = False
    ) -> list[can.Message]:
        """VehiclePose, VehicleMotion and VehicleSteering frames of one measured pose."""
        return self._encode_fast(SampleKind.POSE, pose, counter, saturate)

    def encode_reference(
        self, ref: ReferenceSample, counter: int, *, saturate: bool = False
    ) -> list[can.Message]:
        """ReferencePosition, ReferenceMotion and ReferenceDerivatives frames of one sample."""
        return self._encode_fast(SampleKind.REFERENCE, ref, counter, saturate)

    def encode_command(
        self, cmd: Command, mode: int, counter: int, *, saturate: bool = False
    ) -> can.Message:
        """The ControlCommand frame: set-points and mode (ControlMode)."""
        values = {"steering_angle": cmd.steering_angle, "speed": cmd.speed, "mode": int(mode)}
        (frame,) = self._encode_fast(SampleKind.COMMAND, values, counter, saturate)
        return frame

    def encode_diagnostics(
        self, internals: Mapping[str, float], counter: int, *, saturate: bool = False
    ) -> list[can.Message]:
        """ControllerErrors and ControllerSurfaces frames.

        internals: xe, ye, theta_e (required), s1, s2, status (default 0); other keys ignored.
        """
        return self._encode_fast(SampleKind.DIAGNOSTICS, internals, counter, saturate)

    def encode_bench_control(
        self,
        sample_index: int,
        run_state: int,
        sample_period: float,
        counter: int | None = None,
    ) -> can.Message:
        """The BenchControl heartbeat; counter defaults to sample_index mod 16."""
        counter = sample_counter(sample_index) if counter is None else counter
        values = {
            "sample_index": sample_index,
            "run_state": int(run_state),
            "sample_period": sample_period,
        }
        (frame,) = self._encode_fast(SampleKind.BENCH, values, counter, False)
        return frame

    def secure(self, frame: can.Message, freshness: int) -> list[can.Message]:
        """The authenticator PDU of a secured ``frame`` (SecOC, ``secoc.py``): ``[]`` without an
        authenticator or for a frame no authenticator PDU secures, else one frame.

        freshness: the sample index the frame belongs to; the authenticator uses
        max(freshness, last sent + 1), so it never repeats and cannot wrap within a run.
        """
        layout = self._secured_ids.get(frame.arbitration_id)
        if layout is None or self.authenticator is None:
            return []
        payload = bytes(frame.data)
        counter = payload[1] & 0x0F
        value = self.authenticator.next_freshness(layout.secured.frame_id, freshness)
        mac = self.authenticator.mac(layout.secoc_data_id, payload, value, layout.mac_bits)
        pdu = layout.pdu
        data = pdu.encode(*layout.pdu_values(value, mac), counter)
        return [self._frame(pdu, data, frame.timestamp)]

    # --- decoding ---------------------------------------------------------------------------

    def _parse(self, msg: can.Message) -> tuple[CompiledMessage, bytes, int, dict] | Rejection:
        """Format, id, length, CRC and range checks (stateless)."""
        frame_id = msg.arbitration_id
        if msg.is_error_frame or msg.is_remote_frame or msg.is_fd or msg.is_extended_id:
            return self._format_rejection(msg)
        spec = self._by_id.get(frame_id)
        if spec is None:
            return Rejection(RejectReason.UNKNOWN_ID, frame_id, f"unknown id 0x{frame_id:03X}",
                             msg.timestamp)  # fmt: skip
        data = msg.data
        length = spec.length
        if msg.dlc != length or len(data) != length:
            detail = f"{spec.name}: DLC {msg.dlc}, {len(data)} data bytes, expected {length}"
            return Rejection(RejectReason.LENGTH, frame_id, detail, msg.timestamp)
        data = bytes(data)
        if data[0] != spec.crc(data):
            return Rejection(RejectReason.CRC, frame_id, f"{spec.name}: E2E CRC mismatch (byte 0 "
                             f"= 0x{data[0]:02X})", msg.timestamp)  # fmt: skip
        decoded = spec.decode(data)
        if decoded is None:
            detail = spec.range_detail(spec.unpack(data)[1])
            return Rejection(RejectReason.RANGE, frame_id, detail, msg.timestamp)
        return spec, data, decoded[0], decoded[1]

    @staticmethod
    def _format_rejection(msg: can.Message) -> Rejection:
        frame_id = msg.arbitration_id
        if msg.is_error_frame:
            reason, detail = RejectReason.ERROR_FRAME, "error frame"
        elif msg.is_remote_frame:
            reason, detail = RejectReason.REMOTE, f"remote frame 0x{frame_id:X}"
        elif msg.is_fd:
            reason, detail = RejectReason.FD, f"CAN FD frame 0x{frame_id:X} on a classic CAN bus"
        else:
            reason, detail = RejectReason.EXTENDED_ID, f"extended id 0x{frame_id:08X}"
        return Rejection(reason, frame_id, detail, msg.timestamp)

    def decode(self, msg: can.Message) -> Decoded | Rejection | Skipped:
        """Check and decode one received frame; a Rejection is also counted in ``rejections``,
        a ``Skipped`` (secured frame awaiting its authenticator, or an authenticator PDU on a
        codec without a key) in ``skipped``.

        The common case -- a well-formed frame of a known id that passes every check -- takes
        a straight path; anything else the general one (``_decode_checked``), which runs the
        same checks in order and names the first that fails. Only the counter check has state,
        and it runs exactly once per frame, on either path.
        """
        frame_id = msg.arbitration_id
        spec = self._by_id.get(frame_id)
        data = msg.data
        if not (spec is None or msg.is_error_frame or msg.is_remote_frame or msg.is_fd
                or msg.is_extended_id or frame_id in self._secoc_ids
                or msg.dlc != spec.length or len(data) != spec.length):  # fmt: skip
            data = bytes(data)
            if data[0] == spec.crc(data):
                decoded = spec.decode(data)
                if decoded is not None:
                    counter, signals = decoded
                    status = self.tracker.check(frame_id, counter)
                    name = spec.name
                    if status is _OK or status.accepted:
                        accepted = self.accepted
                        accepted[name] = accepted.get(name, 0) + 1
                        return Decoded(name, frame_id, signals, counter, msg.timestamp)
                    detail = f"{name}: alive counter {counter} {status.value}"
                    self.rejections.add(RejectReason.COUNTER)
                    return Rejection(RejectReason.COUNTER, frame_id, detail, msg.timestamp)
        result = self._decode_checked(msg)
        cls = result.__class__
        if cls is Decoded:
            self.accepted[result.message_name] += 1  # type: ignore[union-attr]
        elif cls is Rejection:
            self.rejections.add(result.reason)  # type: ignore[union-attr]
        else:
            self.skipped[result.message_name] += 1  # type: ignore[union-attr]
        return result

    def _decode_checked(self, msg: can.Message) -> Decoded | Rejection | Skipped:
        parsed = self._parse(msg)
        if parsed.__class__ is Rejection:
            return parsed  # type: ignore[return-value]
        spec, data, counter, signals = parsed  # type: ignore[misc]
        if spec.frame_id in self._secoc_ids:
            authenticated = self._authenticate(spec, data, counter, signals, msg)
            if authenticated is not None:
                if authenticated.__class__ is not tuple:
                    return authenticated  # type: ignore[return-value]
                spec, counter, signals, msg = authenticated  # type: ignore[misc]
        status = self.tracker.check(spec.frame_id, counter)
        if not status.accepted:
            detail = f"{spec.name}: alive counter {counter} {status.value}"
            return Rejection(RejectReason.COUNTER, spec.frame_id, detail, msg.timestamp)
        return Decoded(spec.name, spec.frame_id, signals, counter, msg.timestamp)

    def _authenticate(self, spec: CompiledMessage, data: bytes, counter: int,
                      signals: dict, msg: can.Message):  # fmt: skip
        """SecOC step: None (not a SecOC frame, go on), a Skipped/Rejection to return, or the
        (spec, counter, values, msg) of a secured frame its authenticator PDU just verified."""
        frame_id = spec.frame_id
        layout = self._auth_by_id.get(frame_id)
        if layout is None:
            if frame_id not in self._secured_ids or self.authenticator is None:
                return None
            previous = self._held.get(frame_id)
            self._held[frame_id] = (data, counter, signals, msg)
            if previous is not None:
                self.rejections.add(RejectReason.UNAUTHENTICATED)
            return Skipped(spec.name, frame_id, "held until its authenticator PDU", msg.timestamp)
        if self.authenticator is None:
            return Skipped(spec.name, frame_id, "authenticator PDU not verified (no key)",
                           msg.timestamp)  # fmt: skip
        secured = layout.secured
        held = self._held.pop(secured.frame_id, None)
        if held is None or held[1] != counter:
            if held is not None:
                self.rejections.add(RejectReason.UNAUTHENTICATED)  # the held frame, never verified
            return Rejection(RejectReason.UNAUTHENTICATED, frame_id, f"{spec.name}: no "
                             f"{secured.name} frame with counter {counter} to authenticate",
                             msg.timestamp)  # fmt: skip
        secured_data, secured_counter, secured_signals, secured_msg = held
        truncated, mac = layout.pdu_fields(signals)
        verdict = self.authenticator.verify(secured.frame_id, layout.secoc_data_id,
                                            secured_data, truncated, layout.freshness_bits,
                                            mac, layout.mac_bits)  # fmt: skip
        if verdict is not None:
            reason = RejectReason.FRESHNESS if verdict == "stale" else RejectReason.MAC
            detail = (f"{secured.name}: freshness not newer than the last accepted (replayed or "
                      "stale)" if verdict == "stale" else f"{secured.name}: MAC mismatch")
            return Rejection(reason, secured.frame_id, detail, msg.timestamp)
        return secured, secured_counter, secured_signals, secured_msg

    def decode_stateless(self, msg: can.Message) -> Decoded | Rejection:
        """Like ``decode`` but without the counter check, authentication and counting (tools)."""
        parsed = self._parse(msg)
        if parsed.__class__ is Rejection:
            return parsed  # type: ignore[return-value]
        spec, _, counter, signals = parsed  # type: ignore[misc]
        return Decoded(spec.name, spec.frame_id, signals, counter, msg.timestamp)

    def reset(self) -> None:
        """Forget every alive-counter and freshness state and zero the counts (new run)."""
        self.tracker.reset()
        self.rejections.clear()
        self.accepted.clear()
        self.skipped.clear()
        self._held.clear()
        if self.authenticator is not None:
            self.authenticator.reset()

    # --- samples ----------------------------------------------------------------------------

    def sample_value(
        self, kind: SampleKind, signals_by_message: Mapping[str, Mapping[str, float]]
    ) -> SampleValue:
        """Build the domain value of ``kind`` from decoded signals keyed by message name."""
        try:
            return self._kinds[kind].from_signals(signals_by_message)  # type: ignore[return-value]
        except Irregular:
            pass
        values = {
            field_name: signals_by_message[message_name][signal_name]
            for field_name, (message_name, signal_name) in SIGNAL_MAP[kind].items()
        }
        return _domain_value(kind, values)

    def decode_own(self, kind: SampleKind, frames: Iterable[can.Message]) -> SampleValue:
        """What a receiver decodes from frames this codec just encoded.

        The values are the payload decoded exactly as in ``decode``; the E2E and range checks
        are skipped because the encoder produced and range-checked them.
        """
        rows = {}
        for frame in frames:
            spec = self._by_id[frame.arbitration_id]
            rows[spec.name] = spec.unpack(bytes(frame.data))[1]
        kind_codec = self._kinds[kind]
        if kind_codec.complete:
            return kind_codec.from_values(*[rows[m.name] for m in kind_codec.messages])  # type: ignore
        values = {}
        for field, plan_index, signal_index in self._field_of[kind]:
            values[field] = rows[self._plans[kind][plan_index].compiled.name][signal_index]
        return _domain_value(kind, values)

    def _quantized(self, kind: SampleKind, values: Mapping[str, float],
                   saturate: bool) -> dict[str, float]:  # fmt: skip
        """Encode -> decode of a sample's fields without building frames (same checks)."""
        rows = [spec.quantize(*row) for spec, row in self._values(kind, values, saturate)]
        return {field: rows[plan_index][signal_index]
                for field, plan_index, signal_index in self._field_of[kind]}  # fmt: skip

    def _quantize_fast(self, kind: SampleKind, source: object, saturate: bool) -> object | None:
        """The generated quantisation (``kinds.KindCodec``); None for irregular input."""
        kind_codec = self._kinds[kind]
        try:
            if saturate:
                return kind_codec.quantize_saturated(source)
            return kind_codec.quantize(source)
        except (Irregular, KeyError):
            return None

    def quantize_pose(self, pose: VehiclePose, *, saturate: bool = False) -> VehiclePose:
        """The pose a receiver decodes after ``encode_pose`` (encode -> decode)."""
        fast = self._quantize_fast(SampleKind.POSE, pose, saturate)
        if fast is not None:
            return fast  # type: ignore[return-value]
        values = self._quantized(SampleKind.POSE, _fields(pose), saturate)
        return VehiclePose(**{k: float(v) for k, v in values.items()})

    def quantize_reference(
        self, ref: ReferenceSample, *, saturate: bool = False
    ) -> ReferenceSample:
        """The reference a receiver decodes after ``encode_reference``."""
        fast = self._quantize_fast(SampleKind.REFERENCE, ref, saturate)
        if fast is not None:
            return fast  # type: ignore[return-value]
        values = self._quantized(SampleKind.REFERENCE, _fields(ref), saturate)
        return ReferenceSample(**{k: float(v) for k, v in values.items()})

    def quantize_command(self, cmd: Command, *, saturate: bool = False) -> Command:
        """The command a receiver decodes after ``encode_command``."""
        values = {"steering_angle": cmd.steering_angle, "speed": cmd.speed,
                  "mode": int(ControlMode.TRACKING)}  # fmt: skip
        fast = self._quantize_fast(SampleKind.COMMAND, values, saturate)
        if fast is not None:
            return fast.command  # type: ignore[attr-defined]
        quantized = self._quantized(SampleKind.COMMAND, values, saturate)
        return Command(float(quantized["steering_angle"]), float(quantized["speed"]))

    def quantize_diagnostics(
        self, internals: Mapping[str, float], *, saturate: bool = False
    ) -> dict[str, float]:
        """The diagnostics a receiver decodes after ``encode_diagnostics``."""
        fast = self._quantize_fast(SampleKind.DIAGNOSTICS, internals, saturate)
        if fast is not None:
            return fast  # type: ignore[return-value]
        values = self._quantized(SampleKind.DIAGNOSTICS, {**DIAGNOSTIC_DEFAULTS, **internals},
                                 saturate)  # fmt: skip
        value = _domain_value(SampleKind.DIAGNOSTICS, values)
        assert isinstance(value, dict)
        return value


def _check_counter(counter: int) -> None:
    if counter.__class__ is not int or not 0 <= counter < e2e.COUNTER_MODULUS:
        raise ValueError(
            f"alive counter must be an int 0..{e2e.COUNTER_MODULUS - 1}, got {counter!r}"
        )


_OBJECT_KINDS = frozenset({SampleKind.POSE, SampleKind.REFERENCE})
_POSE_FIELDS = tuple(SIGNAL_MAP[SampleKind.POSE])
_REFERENCE_FIELDS = tuple(SIGNAL_MAP[SampleKind.REFERENCE])


def _fields(value: VehiclePose | ReferenceSample) -> dict[str, float]:
    names = _POSE_FIELDS if isinstance(value, VehiclePose) else _REFERENCE_FIELDS
    return {name: getattr(value, name) for name in names}


def _domain_value(kind: SampleKind, values: Mapping[str, float]) -> SampleValue:
    """The domain object of ``kind`` from its fields' decoded values."""
    if kind is SampleKind.POSE:
        return VehiclePose(**{k: float(v) for k, v in values.items()})
    if kind is SampleKind.REFERENCE:
        return ReferenceSample(**{k: float(v) for k, v in values.items()})
    if kind is SampleKind.COMMAND:
        command = Command(float(values["steering_angle"]), float(values["speed"]))
        return CommandSample(command, ControlMode(int(values["mode"])))
    if kind is SampleKind.DIAGNOSTICS:
        return {k: int(v) if k == "status" else float(v) for k, v in values.items()}
    return BenchState(
        int(values["sample_index"]),
        RunState(int(values["run_state"])),
        float(values["sample_period"]),
    )
