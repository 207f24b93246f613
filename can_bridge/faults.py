"""Fault injection on purpose: a python-can bus wrapper that corrupts what a node sends.

``FaultyBus(bus, faults)`` is a ``can.BusABC``: receiving passes straight through, every frame
given to ``send`` goes through the active faults first. Time is counted in *cycles*: one cycle
per frame of the node's first id (``cycle_id``; the controller's ControlCommand, the plant's
BenchControl), i.e. one per sample in lockstep and in real time alike, so a fault spec means
the same samples on the virtual bus and on vcan0, and a seeded run is reproducible.

Spec (``--faults``; several joined by ``;``)::

    KIND[@START[+DURATION]][:key=value,...]

    drop       drop the frame (p = probability)
    delay      hold the frame for n cycles (default 2), then send it before the fresh one
    duplicate  send the frame twice
    reorder    hold the frame, send it right after the next matching frame
    bitflip    flip one bit of the payload (bit = 0..63, default a seeded random one)
    stuck      the signal values freeze at the first affected frame; counter and CRC stay
               fresh (a stuck sensor or actuator E2E cannot see)
    babble     a babbling idiot: n frames (default 100) of id (default 0x000) per cycle
    forge      before each matching ControlCommand, a forged one with the same alive
               counter and a valid E2E CRC (built from the public DBC): steering, speed
    kill       the node goes silent for good (the bench also SIGKILLs a controller process)
    replace    the controller is replaced by a fresh instance at START (new identity, law and
               codec state reset; a controller process is SIGKILLed and started anew): applied
               by the bench, not by this wrapper

Common keys: ``p`` (probability per frame, default 1), ``ids`` (frame ids, ``/``-separated,
default: the node's command or pose id), ``seed`` (default 0). Every rejection of a spec is a
ValueError with a one-line reason.
"""

from __future__ import annotations

import random
from collections import Counter
from dataclasses import dataclass, field

import can

from can_bridge.codec import Codec, CommandSample, ControlMode, Decoded, SampleKind
from core.types import Command

FAULT_KINDS: tuple[str, ...] = ("drop", "delay", "duplicate", "reorder", "bitflip", "stuck",
                                "babble", "forge", "kill", "replace")  # fmt: skip
SIDES: tuple[str, ...] = ("controller", "plant")
_KEYS: dict[str, tuple[str, ...]] = {
    "drop": (), "delay": ("n",), "duplicate": (), "reorder": (), "bitflip": ("bit",),
    "stuck": (), "babble": ("n", "id"), "forge": ("steering", "speed", "mode"), "kill": (),
    "replace": (),
}  # fmt: skip
_COMMON = ("p", "ids", "seed", "side")


@dataclass(frozen=True)
class FaultSpec:
    """One fault: kind, active cycles [start, start + duration), parameters."""

    kind: str
    start: int = 0
    duration: int | None = None
    probability: float = 1.0
    ids: tuple[int, ...] | None = None
    seed: int = 0
    side: str = "controller"
    params: dict[str, float] = field(default_factory=dict)

    def active(self, cycle: int) -> bool:
        return cycle >= self.start and (self.duration is None or cycle < self.start + self.duration)

    def text(self) -> str:
        """The spec back as text (for reports)."""
        window = f"@{self.start}" + (f"+{self.duration}" if self.duration is not None else "")
        keys: dict[str, object] = {k: f"{v:g}" for k, v in self.params.items()}
        if self.probability != 1.0:
            keys["p"] = repr(self.probability)
        if self.ids is not None:
            keys["ids"] = "/".join(f"0x{i:X}" for i in self.ids)
        if self.seed:
            keys["seed"] = self.seed
        if self.side != "controller":
            keys["side"] = self.side
        tail = ",".join(f"{k}={v}" for k, v in keys.items())
        return self.kind + window + (f":{tail}" if tail else "")


def _number(text: str, what: str) -> float:
    try:
        return float(int(text, 0)) if text.lower().startswith("0x") else float(text)
    except ValueError:
        raise ValueError(f"fault {what}: not a number: {text!r}") from None


def _count(text: str, what: str, minimum: int = 0) -> int:
    try:
        value = int(text, 0)
    except ValueError:
        raise ValueError(f"fault {what}: not an integer: {text!r}") from None
    if value < minimum:
        raise ValueError(f"fault {what}: must be >= {minimum}, got {value}")
    return value


def parse_faults(text: str) -> list[FaultSpec]:
    """``KIND[@START[+DURATION]][:key=value,...]`` joined by ``;`` -> specs (ValueError)."""
    specs = []
    for raw in text.split(";"):
        item = raw.strip()
        if not item:
            continue
        head, _, tail = item.partition(":")
        kind, _, window = head.partition("@")
        kind = kind.strip().lower()
        if kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault {kind!r} (known: {', '.join(FAULT_KINDS)})")
        start, duration = 0, None
        if window:
            first, plus, length = window.partition("+")
            start = _count(first, f"{kind} start")
            duration = _count(length, f"{kind} duration", 1) if plus else None
        probability, ids, seed, side = 1.0, None, 0, "controller"
        params: dict[str, float] = {}
        for pair in filter(None, (p.strip() for p in tail.split(","))):
            key, eq, value = pair.partition("=")
            key = key.strip()
            if not eq:
                raise ValueError(f"fault {kind}: expected key=value, got {pair!r}")
            if key not in _COMMON + _KEYS[kind]:
                allowed = ", ".join(_COMMON + _KEYS[kind])
                raise ValueError(f"fault {kind}: unknown key {key!r} (expected one of {allowed})")
            if key == "p":
                probability = _number(value, f"{kind} p")
                if not 0.0 <= probability <= 1.0:
                    raise ValueError(f"fault {kind} p: must be in [0, 1], got {probability}")
            elif key == "ids":
                ids = tuple(_count(v, f"{kind} ids") for v in value.split("/"))
                if any(i > 0x7FF for i in ids):
                    raise ValueError(f"fault {kind} ids: 11-bit ids only, got {value}")
            elif key == "seed":
                seed = _count(value, f"{kind} seed")
            elif key == "side":
                if value not in SIDES:
                    raise ValueError(f"fault {kind} side: must be one of {', '.join(SIDES)}")
                side = value
            else:
                params[key] = _number(value, f"{kind} {key}")
        _check_params(kind, params)
        if kind == "replace" and side != "controller":
            raise ValueError("fault replace: replaces the controller (side=controller only)")
        specs.append(FaultSpec(kind, start, duration, probability, ids, seed, side, params))
    if not specs:
        raise ValueError("empty fault spec")
    return specs


def _check_params(kind: str, params: dict[str, float]) -> None:
    if kind == "delay" and params.get("n", 2) < 1:
        raise ValueError("fault delay n: must be >= 1 cycle")
    if kind == "bitflip" and not 0 <= params.get("bit", 0) < 64:
        raise ValueError("fault bitflip bit: must be in 0..63")
    if kind == "babble" and not (1 <= params.get("n", 100) <= 10_000
                                 and 0 <= params.get("id", 0) <= 0x7FF):  # fmt: skip
        raise ValueError("fault babble: n in 1..10000, id in 0..0x7FF")
    if kind == "forge" and params.get("mode", ControlMode.TRACKING) not in set(ControlMode):
        raise ValueError(f"fault forge mode: one of {[int(m) for m in ControlMode]}")
    for key in ("n", "bit", "id", "mode"):
        if key in params and params[key] != int(params[key]):
            raise ValueError(f"fault {kind} {key}: must be an integer")


class FaultyBus(can.BusABC):
    """``bus`` with ``faults`` applied to every frame sent through it (see module doc)."""

    def __init__(
        self,
        bus: can.BusABC,
        faults: list[FaultSpec],
        *,
        default_ids: tuple[int, ...],
        cycle_id: int | None = None,
        codec: Codec | None = None,
    ) -> None:
        super().__init__(channel=getattr(bus, "channel_info", None))
        self.bus = bus
        self.faults = faults
        self.default_ids = default_ids
        self.cycle_id = cycle_id
        self.codec = codec if codec is not None else Codec()
        self.cycle = -1
        self.killed = False
        self.counts: Counter[str] = Counter()
        self._rngs = [random.Random(f"{spec.seed}:{i}:{spec.kind}")
                      for i, spec in enumerate(faults)]  # fmt: skip
        self._delayed: list[tuple[int, can.Message]] = []  # (due cycle, frame)
        self._reorder: dict[int, can.Message] = {}  # fault index -> held frame
        self._stuck: dict[tuple[int, int], Decoded] = {}  # (fault index, id) -> frozen values
        self.channel_info = f"faults on {getattr(bus, 'channel_info', 'bus')}"

    # --- can.BusABC ------------------------------------------------------------------------

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self.bus.recv(timeout), True  # the wrapped bus has applied its filters

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.cycle_id is None:
            self.cycle_id = msg.arbitration_id
        if msg.arbitration_id == self.cycle_id:
            self.cycle += 1
            self._new_cycle(timeout, msg.timestamp)
        if self.killed:
            self.counts["kill"] += 1
            return
        for frame in self._apply(msg):
            self.bus.send(frame, timeout)

    def shutdown(self) -> None:
        super().shutdown()
        self.bus.shutdown()

    @property
    def state(self) -> can.BusState:
        return self.bus.state

    # --- faults ----------------------------------------------------------------------------

    def _new_cycle(self, timeout: float | None, timestamp: float) -> None:
        for i, spec in enumerate(self.faults):
            if not spec.active(self.cycle):
                continue
            if spec.kind == "kill":
                self.killed = True
            elif spec.kind == "babble" and not self.killed:
                frame_id = int(spec.params.get("id", 0))
                rng = self._rngs[i]
                for _ in range(int(spec.params.get("n", 100))):
                    self.counts["babble"] += 1
                    self.bus.send(can.Message(timestamp=timestamp, arbitration_id=frame_id,
                                              is_extended_id=False, data=rng.randbytes(8)),
                                  timeout)  # fmt: skip
        due = [frame for cycle, frame in self._delayed if cycle <= self.cycle]
        self._delayed = [(c, f) for c, f in self._delayed if c > self.cycle]
        if not self.killed:
            for frame in due:
                self.bus.send(frame, timeout)

    def _matches(self, i: int, spec: FaultSpec, msg: can.Message) -> bool:
        ids = spec.ids if spec.ids is not None else self.default_ids
        if not spec.active(self.cycle) or msg.arbitration_id not in ids:
            return False
        return spec.probability >= 1.0 or self._rngs[i].random() < spec.probability

    def _apply(self, msg: can.Message) -> list[can.Message]:
        out = [msg]
        for i, spec in enumerate(self.faults):
            if spec.kind in ("kill", "babble", "replace"):
                continue
            next_out: list[can.Message] = []
            for frame in out:
                if not self._matches(i, spec, frame):
                    next_out.append(frame)
                    continue
                self.counts[spec.kind] += 1
                next_out.extend(self._one(i, spec, frame))
            if spec.kind == "reorder" and not spec.active(self.cycle) and i in self._reorder:
                next_out.append(self._reorder.pop(i))  # the window closed on a held frame
            out = next_out
        return out

    def _one(self, i: int, spec: FaultSpec, frame: can.Message) -> list[can.Message]:
        kind = spec.kind
        if kind == "drop":
            return []
        if kind == "duplicate":
            return [frame, _copy(frame)]
        if kind == "delay":
            self._delayed.append((self.cycle + int(spec.params.get("n", 2)), frame))
            return []
        if kind == "reorder":  # pairs swap: hold one, send it after the next
            if i in self._reorder:
                return [frame, self._reorder.pop(i)]
            self._reorder[i] = frame
            return []
        if kind == "bitflip":
            bit = int(spec.params["bit"]) if "bit" in spec.params else self._rngs[i].randrange(
                8 * max(len(frame.data), 1))
            data = bytearray(frame.data)
            if bit // 8 < len(data):
                data[bit // 8] ^= 1 << (bit % 8)
            return [_copy(frame, bytes(data))]
        if kind == "stuck":
            return [self._stuck_frame(i, frame)]
        if kind == "forge":
            return [*self._forged(spec, frame), frame]
        raise AssertionError(kind)

    def _stuck_frame(self, i: int, frame: can.Message) -> can.Message:
        decoded = self.codec.decode_stateless(frame)
        if not isinstance(decoded, Decoded):
            return frame  # not a bench frame: nothing to freeze
        frozen = self._stuck.setdefault((i, frame.arbitration_id), decoded)
        out = self.codec.encode_signals(decoded.message_name, frozen.signals, decoded.counter)
        out.timestamp = frame.timestamp
        return out

    def _forged(self, spec: FaultSpec, frame: can.Message) -> list[can.Message]:
        decoded = self.codec.decode_stateless(frame)
        if not isinstance(decoded, Decoded) or (
            self.codec.kind_of(decoded.message_name) is not SampleKind.COMMAND
        ):
            return []
        real = self.codec.sample_value(SampleKind.COMMAND, {decoded.message_name: decoded.signals})
        assert isinstance(real, CommandSample)
        command = Command(spec.params.get("steering", 0.35),
                          spec.params.get("speed", real.command.speed))  # fmt: skip
        mode = ControlMode(int(spec.params.get("mode", ControlMode.TRACKING)))
        forged = self.codec.encode_command(command, mode, decoded.counter, saturate=True)
        forged.timestamp = frame.timestamp
        return [forged]


def _copy(frame: can.Message, data: bytes | None = None) -> can.Message:
    return can.Message(timestamp=frame.timestamp, arbitration_id=frame.arbitration_id,
                       is_extended_id=frame.is_extended_id, dlc=frame.dlc,
                       data=bytes(frame.data) if data is None else data)  # fmt: skip
