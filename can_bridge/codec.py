"""Frame codec of the bench: physical values <-> classic CAN frames through the DBC.

Every layout and scale factor comes from ``dbc/canloop.dbc`` through cantools
(``Message.encode`` / ``Message.decode``, strict); this module only maps the domain types of
``core.types`` to DBC signal names (``SIGNAL_MAP``) and adds AUTOSAR E2E Profile 2
(``can_bridge.e2e``). One sample k is several frames that all carry alive counter k mod 16;
``SampleAssembler`` hands out a sample only when all of its frames with one counter arrived.

Receive pipeline of ``Codec.decode`` (first failing step names the rejection):

    frame format (classic, data, 11-bit) -> known id -> DLC = DBC length -> Profile 2 CRC
    -> alive counter (repeat / jump) -> every signal within its DBC [min, max]

Encoding never wraps an integer silently: a value outside its signal's DBC range raises
ValueError, unless the caller asks for ``saturate=True`` (clamp to the DBC range). The one
deliberate normalisation is of orientations (yaw, heading error): one outside its DBC range
(about [-pi, pi]) is wrapped onto [-pi, pi] first, which is the identity on the circle.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag, StrEnum
from functools import lru_cache

import can
import cantools
from cantools.database.can import Database

from can_bridge import e2e
from core.status import ControllerStatus
from core.types import Command, ReferenceSample, VehiclePose
from dbc import e2e_data_id, load_database

CRC_SUFFIX = "_CRC"
COUNTER_SUFFIX = "_Counter"
"""E2E signals of message M are named M_CRC (byte 0) and M_Counter (byte 1, bits 0-3)."""

RANGE_SLACK = 1e-6
"""Range-check slack in units of a signal's scale: cantools' own on strict encode, so a frame
is accepted on decode exactly when its values would pass cantools' encode check."""


class ControlMode(IntEnum):
    """ControlCommand.ControlMode (VAL_ table of the DBC)."""

    OFF = 0
    TRACKING = 1
    SAFE_STOP = 2


class RunState(IntEnum):
    """BenchControl.RunState (VAL_ table of the DBC)."""

    IDLE = 0
    RUNNING = 1
    FINISHED = 2
    ABORTED = 3


class DiagnosticStatus(IntFlag):
    """Bits of ControllerSurfaces.ControllerStatus (the diagnostics' ``status``): the
    controller's own bits (core/status.py, defined there once) plus the bench's."""

    SPEED_GUARD = int(ControllerStatus.SPEED_GUARD)
    STEERING_SATURATED = int(ControllerStatus.STEERING_SATURATED)
    SURFACE_GUARD = int(ControllerStatus.SINGULARITY_GUARD)
    SPEED_ANTI_WINDUP = int(ControllerStatus.SPEED_ANTI_WINDUP)
    INPUTS_STALE = 1 << 4
    PLANT_SAFE_STOP = 1 << 5
    SOLVER_FALLBACK = int(ControllerStatus.SOLVER_FALLBACK)


class SampleKind(StrEnum):
    """The groups of frames that make up one sample."""

    POSE = "pose"
    REFERENCE = "reference"
    COMMAND = "command"
    DIAGNOSTICS = "diagnostics"
    BENCH = "bench"


SIGNAL_MAP: dict[SampleKind, dict[str, tuple[str, str]]] = {
    SampleKind.POSE: {
        "x": ("VehiclePose", "VehicleX"),
        "y": ("VehiclePose", "VehicleY"),
        "yaw": ("VehicleMotion", "VehicleYaw"),
        "speed": ("VehicleMotion", "VehicleSpeed"),
        "yaw_rate": ("VehicleMotion", "VehicleYawRate"),
        "steering_angle": ("VehicleSteering", "VehicleSteeringAngle"),
    },
    SampleKind.REFERENCE: {
        "x": ("ReferencePosition", "RefX"),
        "y": ("ReferencePosition", "RefY"),
        "yaw": ("ReferenceMotion", "RefYaw"),
        "speed": ("ReferenceMotion", "RefSpeed"),
        "yaw_rate": ("ReferenceMotion", "RefYawRate"),
        "accel": ("ReferenceDerivatives", "RefAccel"),
        "yaw_accel": ("ReferenceDerivatives", "RefYawAccel"),
        "t": ("ReferenceDerivatives", "RefTime"),
    },
    SampleKind.COMMAND: {
        "steering_angle": ("ControlCommand", "SteeringAngleCmd"),
        "speed": ("ControlCommand", "SpeedCmd"),
        "mode": ("ControlCommand", "ControlMode"),
    },
    SampleKind.DIAGNOSTICS: {
        "xe": ("ControllerErrors", "LongitudinalError"),
        "ye": ("ControllerErrors", "LateralError"),
        "theta_e": ("ControllerErrors", "HeadingError"),
        "s1": ("ControllerSurfaces", "SlidingSurface1"),
        "s2": ("ControllerSurfaces", "SlidingSurface2"),
        "status": ("ControllerSurfaces", "ControllerStatus"),
    },
    SampleKind.BENCH: {
        "sample_index": ("BenchControl", "SampleIndex"),
        "run_state": ("BenchControl", "RunState"),
        "sample_period": ("BenchControl", "SamplePeriod"),
    },
}
"""Domain field -> (DBC message, DBC signal), per sample kind. Names only: no layout."""

ORIENTATION_FIELDS = frozenset(
    {(SampleKind.POSE, "yaw"), (SampleKind.REFERENCE, "yaw"), (SampleKind.DIAGNOSTICS, "theta_e")}
)
"""Angles on the circle: a value outside its DBC range is wrapped onto [-pi, pi] first."""

INTEGER_FIELDS = frozenset(
    {
        (SampleKind.COMMAND, "mode"),
        (SampleKind.DIAGNOSTICS, "status"),
        (SampleKind.BENCH, "sample_index"),
        (SampleKind.BENCH, "run_state"),
    }
)
"""Fields that must be integral (a fraction would be rounded away by the raw encoding)."""

DIAGNOSTIC_DEFAULTS: dict[str, float] = {"s1": 0.0, "s2": 0.0, "status": 0}
"""Diagnostics a law may leave out (the Lyapunov law has no sliding surfaces)."""


class RejectReason(StrEnum):
    """Why a received frame never reached a controller."""

    CRC = "crc"
    COUNTER = "counter"
    LENGTH = "length"
    RANGE = "range"
    UNKNOWN_ID = "unknown_id"
    EXTENDED_ID = "extended_id"
    REMOTE = "remote"
    ERROR_FRAME = "error_frame"
    FD = "fd"


@dataclass(frozen=True, slots=True)
class Decoded:
    """An accepted frame: physical values by DBC signal name (without CRC and counter)."""

    message_name: str
    frame_id: int
    signals: dict[str, float]
    counter: int
    timestamp: float


@dataclass(frozen=True, slots=True)
class Rejection:
    """A rejected frame: the reason, the frame id and a one-line detail."""

    reason: RejectReason
    frame_id: int
    detail: str
    timestamp: float


class RejectionCounter:
    """Rejected frames counted by reason (``collections.Counter`` underneath)."""

    def __init__(self) -> None:
        self._counts: Counter[RejectReason] = Counter()

    def add(self, reason: RejectReason) -> None:
        self._counts[reason] += 1

    def __getitem__(self, reason: RejectReason) -> int:
        return self._counts[reason]

    def total(self) -> int:
        return self._counts.total()

    def as_dict(self) -> dict[str, int]:
        """Every reason (zeros included), keyed by its string value."""
        return {reason.value: self._counts[reason] for reason in RejectReason}

    def clear(self) -> None:
        self._counts.clear()


@dataclass(frozen=True, slots=True)
class CommandSample:
    """A decoded ControlCommand: the set-points and the controller's mode."""

    command: Command
    mode: ControlMode


@dataclass(frozen=True, slots=True)
class BenchState:
    """A decoded BenchControl: sample index k, run state, sample period Ts [s]."""

    sample_index: int
    run_state: RunState
    sample_period: float


SampleValue = VehiclePose | ReferenceSample | CommandSample | dict[str, float] | BenchState


@dataclass(frozen=True, slots=True)
class Sample:
    """A complete sample: all its frames arrived with the same counter."""

    kind: SampleKind
    counter: int
    value: SampleValue
    timestamp: float


def sample_counter(sample_index: int) -> int:
    """Alive counter of every frame of sample k: k mod 16 (E2E Profile 2)."""
    if isinstance(sample_index, bool) or not isinstance(sample_index, int) or sample_index < 0:
        raise ValueError(f"sample index must be a non-negative int, got {sample_index!r}")
    return sample_index % e2e.COUNTER_MODULUS


@dataclass(frozen=True, slots=True)
class _MessageSpec:
    """What the codec needs of one DBC message, resolved once."""

    message: cantools.database.can.Message
    data_id: int
    crc_name: str
    counter_name: str
    data_signals: tuple[str, ...]
    bounds: tuple[tuple[str, float, float], ...]
    """(signal, lowest, highest) physical value accepted on decode, for every signal."""
    limits: dict[str, tuple[float, float]]
    """signal -> its DBC (minimum, maximum), +-inf where the DBC gives none (for clamping)."""


def _message_spec(message: cantools.database.can.Message) -> _MessageSpec:
    crc_name, counter_name = message.name + CRC_SUFFIX, message.name + COUNTER_SUFFIX
    names = {signal.name for signal in message.signals}
    if crc_name not in names or counter_name not in names:
        raise ValueError(f"DBC message {message.name} lacks {crc_name} / {counter_name}")
    data_id = e2e_data_id(message)
    if data_id is None:
        raise ValueError(f"DBC message {message.name} has no E2EDataID attribute")
    if message.is_extended_frame or message.is_fd:
        raise ValueError(f"DBC message {message.name} is not a classic 11-bit frame")
    data_signals = tuple(
        signal.name for signal in message.signals if signal.name not in (crc_name, counter_name)
    )
    bounds = tuple(
        (
            signal.name,
            -math.inf if signal.minimum is None else signal.minimum - slack,
            math.inf if signal.maximum is None else signal.maximum + slack,
        )
        for signal in message.signals
        for slack in (abs(signal.scale) * RANGE_SLACK,)
    )
    limits = {
        signal.name: (
            -math.inf if signal.minimum is None else signal.minimum,
            math.inf if signal.maximum is None else signal.maximum,
        )
        for signal in message.signals
    }
    return _MessageSpec(message, data_id, crc_name, counter_name, data_signals, bounds, limits)


@lru_cache(maxsize=8192)
def _decode_payload(message: cantools.database.can.Message, data: bytes) -> dict[str, float]:
    """cantools' decode of ``data`` (physical values, no choices); memoised and READ-ONLY.

    In a bench every frame is decoded by several parties (the sender's own quantisation, each
    receiver, a replay's recorded and replayed sides): the same bytes, the same result.
    """
    return message.decode(data, decode_choices=False, scaling=True)  # type: ignore[return-value]


@lru_cache(maxsize=1)
def _project_database() -> Database:
    """The project DBC, loaded once per process and shared by every default Codec."""
    return load_database()


def _finite(name: str, value: float) -> float:
    """``value`` if it is a finite real number, else ValueError naming ``name``."""
    try:
        finite = math.isfinite(value)
    except TypeError:
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not finite or isinstance(value, bool):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return value


class Codec:
    """Encode domain samples to E2E-protected frames and decode/check received frames.

    db: a cantools CAN database (default: the project DBC, loaded strict); every message needs
    ``M_CRC`` / ``M_Counter`` signals and an ``E2EDataID`` attribute.
    max_delta_counter: largest accepted alive-counter step (1: no frame may be lost).
    ``decode`` is stateful (counter tracking, ``rejections``, ``accepted``); encoding and
    ``quantize_*`` are not.
    """

    def __init__(self, db: Database | None = None, *, max_delta_counter: int = 1) -> None:
        self.db = db if db is not None else _project_database()
        self._by_name = {message.name: _message_spec(message) for message in self.db.messages}
        self._by_id = {spec.message.frame_id: spec for spec in self._by_name.values()}
        self._kind_of: dict[str, SampleKind] = {}
        self._messages_of: dict[SampleKind, tuple[str, ...]] = {}
        for kind, fields in SIGNAL_MAP.items():
            for message_name, signal_name in fields.values():
                spec = self._by_name.get(message_name)
                if spec is None or signal_name not in spec.data_signals:
                    raise ValueError(f"DBC lacks signal {message_name}.{signal_name} ({kind})")
                self._kind_of[message_name] = kind
            self._messages_of[kind] = tuple(dict.fromkeys(m for m, _ in fields.values()))
        self.tracker = e2e.CounterTracker(max_delta_counter)
        self.rejections = RejectionCounter()
        self.accepted: Counter[str] = Counter()

    # --- DBC look-ups -----------------------------------------------------------------------

    def message(self, name: str) -> cantools.database.can.Message:
        """The cantools message ``name``; ValueError if the DBC has none."""
        return self._spec(name).message

    def messages_of(self, kind: SampleKind) -> tuple[str, ...]:
        """Names of the messages that make up one sample of ``kind``, in DBC order."""
        return self._messages_of[kind]

    def kind_of(self, message_name: str) -> SampleKind | None:
        """The sample kind message ``message_name`` belongs to (None if it belongs to none)."""
        return self._kind_of.get(message_name)

    def _spec(self, name: str) -> _MessageSpec:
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
        for name, value in signals.items():
            _finite(f"{message_name}.{name}", value)
        return self._encode_frame(self._spec(message_name), signals, counter, saturate, timestamp)

    def _encode_frame(
        self,
        spec: _MessageSpec,
        signals: Mapping[str, float],
        counter: int,
        saturate: bool,
        timestamp: float = 0.0,
    ) -> can.Message:
        """encode_signals without the finiteness check (callers have done it)."""
        if type(counter) is not int or not 0 <= counter < e2e.COUNTER_MODULUS:
            raise ValueError(
                f"alive counter must be an int 0..{e2e.COUNTER_MODULUS - 1}, got {counter!r}"
            )
        if saturate:
            signals = self.clamp(spec.message.name, signals)
        data = {spec.crc_name: 0, spec.counter_name: counter, **signals}
        self._check_encode_range(spec, data)
        try:  # range checked above against the DBC bounds (the same ones decode enforces)
            payload = spec.message.encode(data, strict=False)
        except (cantools.database.EncodeError, KeyError) as error:
            raise ValueError(f"cannot encode {spec.message.name}: {error}") from None
        return can.Message(
            timestamp=timestamp,
            arbitration_id=spec.message.frame_id,
            is_extended_id=False,
            is_fd=False,
            dlc=spec.message.length,
            data=e2e.protect(payload, spec.data_id),
        )

    @staticmethod
    def _check_encode_range(spec: _MessageSpec, data: Mapping[str, float]) -> None:
        """ValueError naming the signal if a value is missing or outside its DBC range."""
        for name, lowest, highest in spec.bounds:
            value = data.get(name)
            if value is None:
                raise ValueError(f"cannot encode {spec.message.name}: signal {name!r} missing")
            if not lowest <= value <= highest:
                signal = spec.message.get_signal_by_name(name)
                raise ValueError(
                    f"cannot encode {spec.message.name}: {name} = {value} is outside "
                    f"[{signal.minimum}, {signal.maximum}] {signal.unit or ''}".rstrip()
                )
        if len(data) != len(spec.bounds):
            unknown = sorted(set(data) - {name for name, _, _ in spec.bounds})
            raise ValueError(f"cannot encode {spec.message.name}: unknown signals {unknown}")

    def _field_value(self, kind: SampleKind, field_name: str, value: float) -> float:
        value = _finite(f"{kind}.{field_name}", value)
        if (kind, field_name) in ORIENTATION_FIELDS:
            message_name, signal_name = SIGNAL_MAP[kind][field_name]
            lowest, highest = self._by_name[message_name].limits[signal_name]
            if not lowest <= value <= highest:  # inside: already on the circle
                value = math.remainder(value, 2.0 * math.pi)
            return value
        if (kind, field_name) in INTEGER_FIELDS:
            if value != int(value):
                raise ValueError(f"{kind}.{field_name} must be an integer, got {value!r}")
            return int(value)
        return value

    def _encode_kind(
        self, kind: SampleKind, values: Mapping[str, float], counter: int, saturate: bool
    ) -> list[can.Message]:
        per_message: dict[str, dict[str, float]] = {name: {} for name in self._messages_of[kind]}
        for field_name, (message_name, signal_name) in SIGNAL_MAP[kind].items():
            if field_name not in values:
                raise ValueError(f"{kind} sample lacks {field_name!r}")
            value = self._field_value(kind, field_name, values[field_name])
            per_message[message_name][signal_name] = value
        return [
            self._encode_frame(self._by_name[name], signals, counter, saturate)
            for name, signals in per_message.items()
        ]

    def encode_pose(
        self, pose: VehiclePose, counter: int, *, saturate: bool = False
    ) -> list[can.Message]:
        """VehiclePose, VehicleMotion and VehicleSteering frames of one measured pose."""
        values = {name: getattr(pose, name) for name in SIGNAL_MAP[SampleKind.POSE]}
        return self._encode_kind(SampleKind.POSE, values, counter, saturate)

    def encode_reference(
        self, ref: ReferenceSample, counter: int, *, saturate: bool = False
    ) -> list[can.Message]:
        """ReferencePosition, ReferenceMotion and ReferenceDerivatives frames of one sample."""
        values = {name: getattr(ref, name) for name in SIGNAL_MAP[SampleKind.REFERENCE]}
        return self._encode_kind(SampleKind.REFERENCE, values, counter, saturate)

    def encode_command(
        self, cmd: Command, mode: int, counter: int, *, saturate: bool = False
    ) -> can.Message:
        """The ControlCommand frame: set-points and mode (ControlMode)."""
        values = {"steering_angle": cmd.steering_angle, "speed": cmd.speed, "mode": int(mode)}
        (frame,) = self._encode_kind(SampleKind.COMMAND, values, counter, saturate)
        return frame

    def encode_diagnostics(
        self, internals: Mapping[str, float], counter: int, *, saturate: bool = False
    ) -> list[can.Message]:
        """ControllerErrors and ControllerSurfaces frames.

        internals: xe, ye, theta_e (required), s1, s2, status (default 0); other keys ignored.
        """
        values = {**DIAGNOSTIC_DEFAULTS, **internals}
        return self._encode_kind(SampleKind.DIAGNOSTICS, values, counter, saturate)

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
        (frame,) = self._encode_kind(SampleKind.BENCH, values, counter, False)
        return frame

    # --- decoding ---------------------------------------------------------------------------

    def _parse(self, msg: can.Message) -> tuple[_MessageSpec, dict[str, float]] | Rejection:
        """Format, id, length and CRC checks, then cantools' decode (no counter, no range)."""
        frame_id, timestamp = msg.arbitration_id, msg.timestamp

        def reject(reason: RejectReason, detail: str) -> Rejection:
            return Rejection(reason, frame_id, detail, timestamp)

        if msg.is_error_frame:
            return reject(RejectReason.ERROR_FRAME, "error frame")
        if msg.is_remote_frame:
            return reject(RejectReason.REMOTE, f"remote frame 0x{frame_id:X}")
        if msg.is_fd:
            return reject(RejectReason.FD, f"CAN FD frame 0x{frame_id:X} on a classic CAN bus")
        if msg.is_extended_id:
            return reject(RejectReason.EXTENDED_ID, f"extended id 0x{frame_id:08X}")
        spec = self._by_id.get(frame_id)
        if spec is None:
            return reject(RejectReason.UNKNOWN_ID, f"unknown id 0x{frame_id:03X}")
        name, length = spec.message.name, spec.message.length
        if msg.dlc != length or len(msg.data) != length:
            return reject(
                RejectReason.LENGTH,
                f"{name}: DLC {msg.dlc}, {len(msg.data)} data bytes, expected {length}",
            )
        data = bytes(msg.data)
        if not e2e.crc_ok(data, spec.data_id):
            return reject(RejectReason.CRC, f"{name}: E2E CRC mismatch (byte 0 = 0x{data[0]:02X})")
        try:
            decoded = _decode_payload(spec.message, data)
        except cantools.database.DecodeError as error:
            return reject(RejectReason.LENGTH, f"{name}: {error}")
        return spec, decoded  # type: ignore[return-value]

    def _range_rejection(
        self, spec: _MessageSpec, decoded: dict[str, float], msg: can.Message
    ) -> Rejection | None:
        """RANGE rejection if a decoded physical value lies outside its DBC [min, max]."""
        for name, lowest, highest in spec.bounds:
            value = decoded[name]
            if not lowest <= value <= highest:
                signal = spec.message.get_signal_by_name(name)
                detail = (
                    f"{spec.message.name}.{name} = {value} {signal.unit or ''}".rstrip()
                    + f" is outside [{signal.minimum}, {signal.maximum}]"
                )
                return Rejection(RejectReason.RANGE, msg.arbitration_id, detail, msg.timestamp)
        return None

    def _accept(self, spec: _MessageSpec, decoded: dict[str, float], msg: can.Message) -> Decoded:
        counter = int(decoded[spec.counter_name])
        signals = {name: decoded[name] for name in spec.data_signals}
        return Decoded(spec.message.name, spec.message.frame_id, signals, counter, msg.timestamp)

    def decode(self, msg: can.Message) -> Decoded | Rejection:
        """Check and decode one received frame; a Rejection is also counted in ``rejections``."""
        result = self._decode_checked(msg)
        if isinstance(result, Rejection):
            self.rejections.add(result.reason)
        else:
            self.accepted[result.message_name] += 1
        return result

    def _decode_checked(self, msg: can.Message) -> Decoded | Rejection:
        parsed = self._parse(msg)
        if isinstance(parsed, Rejection):
            return parsed
        spec, decoded = parsed
        counter = int(decoded[spec.counter_name])
        status = self.tracker.check(spec.message.frame_id, counter)
        if not status.accepted:
            detail = f"{spec.message.name}: alive counter {counter} {status.value}"
            return Rejection(RejectReason.COUNTER, msg.arbitration_id, detail, msg.timestamp)
        rejection = self._range_rejection(spec, decoded, msg)
        if rejection is not None:
            return rejection
        return self._accept(spec, decoded, msg)

    def decode_stateless(self, msg: can.Message) -> Decoded | Rejection:
        """Like ``decode`` but without the counter check and without counting (for tools)."""
        parsed = self._parse(msg)
        if isinstance(parsed, Rejection):
            return parsed
        spec, decoded = parsed
        rejection = self._range_rejection(spec, decoded, msg)
        return rejection if rejection is not None else self._accept(spec, decoded, msg)

    def reset(self) -> None:
        """Forget every alive-counter state and zero the counts (start of a new run)."""
        self.tracker.reset()
        self.rejections.clear()
        self.accepted.clear()

    # --- samples ----------------------------------------------------------------------------

    def sample_value(
        self, kind: SampleKind, signals_by_message: Mapping[str, Mapping[str, float]]
    ) -> SampleValue:
        """Build the domain value of ``kind`` from decoded signals keyed by message name."""
        values = {
            field_name: signals_by_message[message_name][signal_name]
            for field_name, (message_name, signal_name) in SIGNAL_MAP[kind].items()
        }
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

    def decode_own(self, kind: SampleKind, frames: Iterable[can.Message]) -> SampleValue:
        """What a receiver decodes from frames this codec just encoded.

        The values are cantools' decode of the payload, exactly as in ``decode``; the E2E and
        range checks are skipped because ``_encode_frame`` produced and range-checked them.
        """
        signals_by_message: dict[str, dict[str, float]] = {}
        for frame in frames:
            spec = self._by_id[frame.arbitration_id]
            decoded = _decode_payload(spec.message, bytes(frame.data))
            signals_by_message[spec.message.name] = decoded  # type: ignore[assignment]
        return self.sample_value(kind, signals_by_message)

    def quantize_pose(self, pose: VehiclePose, *, saturate: bool = False) -> VehiclePose:
        """The pose a receiver decodes after ``encode_pose`` (encode -> decode via cantools)."""
        value = self.decode_own(SampleKind.POSE, self.encode_pose(pose, 0, saturate=saturate))
        assert isinstance(value, VehiclePose)
        return value

    def quantize_reference(
        self, ref: ReferenceSample, *, saturate: bool = False
    ) -> ReferenceSample:
        """The reference a receiver decodes after ``encode_reference``."""
        frames = self.encode_reference(ref, 0, saturate=saturate)
        value = self.decode_own(SampleKind.REFERENCE, frames)
        assert isinstance(value, ReferenceSample)
        return value

    def quantize_command(self, cmd: Command, *, saturate: bool = False) -> Command:
        """The command a receiver decodes after ``encode_command``."""
        frame = self.encode_command(cmd, ControlMode.TRACKING, 0, saturate=saturate)
        value = self.decode_own(SampleKind.COMMAND, [frame])
        assert isinstance(value, CommandSample)
        return value.command

    def quantize_diagnostics(
        self, internals: Mapping[str, float], *, saturate: bool = False
    ) -> dict[str, float]:
        """The diagnostics a receiver decodes after ``encode_diagnostics``."""
        frames = self.encode_diagnostics(internals, 0, saturate=saturate)
        value = self.decode_own(SampleKind.DIAGNOSTICS, frames)
        assert isinstance(value, dict)
        return value


@dataclass(slots=True)
class _Pending:
    counter: int
    frames: dict[str, Decoded] = field(default_factory=dict)


class SampleAssembler:
    """Combine accepted frames into samples; frames with different counters never mix.

    A partial sample is dropped (counted in ``incomplete``) when a frame of the same kind
    arrives with another counter, or when one of its messages arrives twice.
    """

    def __init__(self, codec: Codec) -> None:
        self._codec = codec
        self._pending: dict[SampleKind, _Pending] = {}
        self.incomplete: Counter[SampleKind] = Counter()
        self.completed: Counter[SampleKind] = Counter()

    def add(self, decoded: Decoded) -> Sample | None:
        """Feed one accepted frame; return the sample it completes, else None."""
        kind = self._codec.kind_of(decoded.message_name)
        if kind is None:
            raise ValueError(f"message {decoded.message_name} belongs to no sample kind")
        pending = self._pending.get(kind)
        if pending is not None and (
            pending.counter != decoded.counter or decoded.message_name in pending.frames
        ):
            self.incomplete[kind] += 1
            pending = None
        if pending is None:
            pending = self._pending[kind] = _Pending(decoded.counter)
        pending.frames[decoded.message_name] = decoded
        if len(pending.frames) < len(self._codec.messages_of(kind)):
            return None
        del self._pending[kind]
        self.completed[kind] += 1
        signals = {name: frame.signals for name, frame in pending.frames.items()}
        timestamp = max(frame.timestamp for frame in pending.frames.values())
        return Sample(kind, pending.counter, self._codec.sample_value(kind, signals), timestamp)

    def pending_kinds(self) -> tuple[SampleKind, ...]:
        """Kinds with a partial sample waiting for more frames."""
        return tuple(self._pending)

    def reset(self) -> None:
        """Drop every partial sample (each counted as incomplete)."""
        for kind in self._pending:
            self.incomplete[kind] += 1
        self._pending.clear()
