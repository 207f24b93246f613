"""Compare the answers of a replay with the recorded ones, sample by sample.

Bit-exact (the default): the replayed ControlCommand, ControllerErrors and ControllerSurfaces
frames must equal the recorded ones byte for byte -- CRC and alive counter included, since the
replay encodes with the same ``Codec``. With tolerances: every data signal of those frames is
compared as a physical value, |recorded - replayed| <= tolerance (heading error on the circle);
the default tolerance of a signal is its DBC resolution (one raw step; 0 for the integer
signals ControlMode and ControllerStatus).

What-if: ``command_metric_deltas`` gives the steering smoothness figures of core.metrics
(RMS rate, total variation, chattering index) of the recorded and replayed command series and
their difference, plus the largest |Delta| of steering and speed. Open loop: the inputs are
the recorded ones, the plant would have answered another controller differently.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum

import can
import numpy as np

from can_bridge.codec import COUNTER_SUFFIX, CRC_SUFFIX, Codec, SampleKind
from can_bridge.sample_table import ANSWER_KINDS, SampleRecord, SampleTable
from core.metrics import chattering_index

TOLERANCE_SLACK = 1e-9
"""Relative slack on a tolerance: one raw step of 1e-4 decodes to 1.0000000000000286e-4."""

CIRCULAR_SIGNALS = frozenset({"HeadingError"})
"""Angles compared on the circle (wrapped difference)."""

INTEGER_SIGNALS = frozenset({"ControlMode", "ControllerStatus"})
"""Compared exactly, whatever the tolerance."""


class Outcome(StrEnum):
    """What the comparison of one sample found."""

    MATCH = "match"
    MISMATCH = "mismatch"
    NO_RECORDED_COMMAND = "no_recorded_command"
    """The replay answered, the log holds no (valid) recorded command for the sample."""
    NOT_REPLAYED = "not_replayed"
    """The log holds a recorded command, the replay produced none."""
    NO_ANSWER = "no_answer"
    """Neither has a command (the sample's inputs were incomplete)."""


@dataclass(frozen=True, slots=True)
class SignalDiff:
    """One signal that differs: physical values (None when the frame is missing)."""

    message: str
    signal: str
    recorded: float | None
    replayed: float | None
    unit: str

    @property
    def delta(self) -> float | None:
        if self.recorded is None or self.replayed is None:
            return None
        return self.replayed - self.recorded


@dataclass(frozen=True, slots=True)
class SampleComparison:
    index: int
    time: float
    counter: int
    outcome: Outcome
    diffs: tuple[SignalDiff, ...] = ()


@dataclass
class Comparison:
    """Every sample's outcome, counted; ``first_divergence`` is the first mismatching one."""

    mode: str
    samples: list[SampleComparison]
    counts: Counter[Outcome] = field(default_factory=Counter)

    @property
    def compared(self) -> int:
        return self.counts[Outcome.MATCH] + self.counts[Outcome.MISMATCH]

    @property
    def first_divergence(self) -> SampleComparison | None:
        return next((s for s in self.samples if s.outcome is Outcome.MISMATCH), None)


def answer_signals(codec: Codec) -> dict[str, str]:
    """Data signal -> message name, for every frame of the controller's answer."""
    e2e_signals = {name + suffix for name in _answer_messages(codec)
                   for suffix in (CRC_SUFFIX, COUNTER_SUFFIX)}  # fmt: skip
    return {
        signal.name: name
        for name in _answer_messages(codec)
        for signal in codec.message(name).signals
        if signal.name not in e2e_signals
    }


def comparable_signals(codec: Codec) -> list[str]:
    """Every answer signal a replay compares: data signals, then each frame's CRC/counter."""
    e2e = [name + suffix for name in _answer_messages(codec)
           for suffix in (CRC_SUFFIX, COUNTER_SUFFIX)]  # fmt: skip
    return [*answer_signals(codec), *e2e]


def _answer_messages(codec: Codec) -> list[str]:
    """ControlCommand, ControllerErrors, ControllerSurfaces (DBC order within a kind)."""
    return [name for kind in ANSWER_KINDS for name in codec.messages_of(kind)]


def default_tolerances(codec: Codec) -> dict[str, float]:
    """The DBC resolution (scale) of every answer signal; 0 for the integer ones."""
    tolerances = {}
    for signal, message_name in answer_signals(codec).items():
        scale = codec.message(message_name).get_signal_by_name(signal).scale
        tolerances[signal] = 0.0 if signal in INTEGER_SIGNALS else float(scale)
    return tolerances


def resolve_tolerances(codec: Codec, overrides: Mapping[str, float]) -> dict[str, float]:
    """Defaults with ``overrides`` applied; ValueError for an unknown signal or a bad value."""
    tolerances = default_tolerances(codec)
    for signal, value in overrides.items():
        if signal not in tolerances:
            raise ValueError(
                f"no answer signal {signal!r} to set a tolerance for; valid: "
                + ", ".join(tolerances)
            )
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"tolerance of {signal} must be finite and >= 0, got {value!r}")
        tolerances[signal] = float(value)
    return tolerances


def _decode_all(codec: Codec, frame: can.Message) -> dict[str, float]:
    """Every signal of an answer frame (CRC and counter too), physical values."""
    message = codec.db.get_message_by_frame_id(frame.arbitration_id)
    return message.decode(bytes(frame.data), decode_choices=False, scaling=True)  # type: ignore


def _frames(record: SampleRecord | None, names: Mapping[int, str]) -> dict[str, can.Message]:
    """The answer frames of a sample by message name."""
    if record is None:
        return {}
    frames = [record.command, *(record.diagnostics or ())]
    return {names[frame.arbitration_id]: frame for frame in frames if frame is not None}


def _unit(codec: Codec, message: str, signal: str) -> str:
    return codec.message(message).get_signal_by_name(signal).unit or ""


def _frame_diffs(
    codec: Codec,
    name: str,
    recorded: can.Message | None,
    replayed: can.Message | None,
    tolerances: Mapping[str, float] | None,
    ignore: frozenset[str] = frozenset(),
) -> list[SignalDiff]:
    """Differing signals of one message; bit-exact when ``tolerances`` is None. Signals in
    ``ignore`` are left out -- and with them the message's CRC, which covers them."""
    if recorded is None and replayed is None:
        return []
    bit_exact = tolerances is None
    if bit_exact and recorded is not None and replayed is not None and (
        bytes(recorded.data) == bytes(replayed.data)
    ):
        return []
    rec = _decode_all(codec, recorded) if recorded is not None else None
    rep = _decode_all(codec, replayed) if replayed is not None else None
    e2e_signals = [name + CRC_SUFFIX, name + COUNTER_SUFFIX]
    signals = [s.name for s in codec.message(name).signals if s.name not in e2e_signals]
    if tolerances is None:  # bit-exact: the E2E bytes too, after the data signals
        signals += e2e_signals
    if ignore.intersection(signals):
        signals = [s for s in signals if s not in ignore and s != name + CRC_SUFFIX]
    diffs = []
    for signal in signals:
        a = None if rec is None else float(rec[signal])
        b = None if rep is None else float(rep[signal])
        if a is not None and b is not None:
            if tolerances is None:
                if a == b:
                    continue
            elif _within(signal, a, b, tolerances[signal]):
                continue
        diffs.append(SignalDiff(name, signal, a, b, _unit(codec, name, signal)))
    return diffs


def _within(signal: str, recorded: float, replayed: float, tolerance: float) -> bool:
    delta = replayed - recorded
    if signal in CIRCULAR_SIGNALS:
        delta = math.remainder(delta, 2.0 * math.pi)
    if signal in INTEGER_SIGNALS:
        return delta == 0.0
    return abs(delta) <= tolerance * (1.0 + TOLERANCE_SLACK)


def compare_tables(
    recorded: SampleTable,
    replayed: SampleTable,
    tolerances: Mapping[str, float] | None = None,
    codec: Codec | None = None,
    ignore: frozenset[str] = frozenset(),
) -> Comparison:
    """Outcome of every sample of either table (matched by sample index); the signals in
    ``ignore`` are not compared (see ``_frame_diffs``)."""
    codec = codec if codec is not None else Codec()
    names = _answer_messages(codec)
    by_id = {codec.message(name).frame_id: name for name in names}
    command_name = codec.messages_of(SampleKind.COMMAND)[0]
    rec_by, rep_by = recorded.by_index(), replayed.by_index()
    comparison = Comparison("tolerance" if tolerances is not None else "bit-exact", [])
    for index in sorted(rec_by.keys() | rep_by.keys()):
        rec, rep = rec_by.get(index), rep_by.get(index)
        anchor = rec if rec is not None else rep
        assert anchor is not None
        rec_frames, rep_frames = _frames(rec, by_id), _frames(rep, by_id)
        has_rec, has_rep = command_name in rec_frames, command_name in rep_frames
        diffs: tuple[SignalDiff, ...] = ()
        if has_rec and has_rep:
            diffs = tuple(
                diff
                for name in names
                for diff in _frame_diffs(
                    codec, name, rec_frames.get(name), rep_frames.get(name), tolerances, ignore
                )
            )
            outcome = Outcome.MISMATCH if diffs else Outcome.MATCH
        elif has_rep:
            outcome = Outcome.NO_RECORDED_COMMAND
        elif has_rec:
            outcome = Outcome.NOT_REPLAYED
        else:
            outcome = Outcome.NO_ANSWER
        comparison.samples.append(
            SampleComparison(index, anchor.time, anchor.counter, outcome, diffs)
        )
        comparison.counts[outcome] += 1
    return comparison


# --- what-if: metric deltas of the command series ----------------------------------------------


@dataclass(frozen=True, slots=True)
class CommandSeries:
    """Steering [rad] and speed [m/s] commands of the samples both runs answered."""

    time: np.ndarray
    recorded_steering: np.ndarray
    replayed_steering: np.ndarray
    recorded_speed: np.ndarray
    replayed_speed: np.ndarray


def command_series(recorded: SampleTable, replayed: SampleTable) -> CommandSeries:
    """Aligned command series (sample index order) over the samples with both commands."""
    rep_by = replayed.by_index()
    rows = []
    for rec in recorded.samples:
        rep = rep_by.get(rec.index)
        if rec.command_value is None or rep is None or rep.command_value is None:
            continue
        a, b = rec.command_value.command, rep.command_value.command
        rows.append((rec.time, a.steering_angle, b.steering_angle, a.speed, b.speed))
    table = np.array(rows, dtype=float).reshape(-1, 5)
    return CommandSeries(*(table[:, i] for i in range(5)))


@dataclass(frozen=True, slots=True)
class MetricDelta:
    name: str
    unit: str
    recorded: float
    replayed: float

    @property
    def delta(self) -> float:
        return self.replayed - self.recorded


def _smoothness(steering: np.ndarray, ts: float) -> dict[str, float]:
    """The steering figures of core.metrics.compute_metrics, on a command series."""
    rate = np.diff(steering) / ts
    return {
        "rms_steering_rate": float(np.sqrt(np.mean(rate**2))) if rate.size else math.nan,
        "steering_total_variation": float(np.sum(np.abs(np.diff(steering)))),
        "chattering_index": chattering_index(steering, ts),
        "max_steering": float(np.max(np.abs(steering))) if steering.size else math.nan,
        "rms_steering": float(np.sqrt(np.mean(steering**2))) if steering.size else math.nan,
    }


METRIC_UNITS = {
    "rms_steering_rate": "rad/s",
    "steering_total_variation": "rad",
    "chattering_index": "",
    "max_steering": "rad",
    "rms_steering": "rad",
    "mean_speed": "m/s",
}


def command_metric_deltas(series: CommandSeries, ts: float) -> list[MetricDelta]:
    """Smoothness and level figures of recorded vs replayed commands (what-if table)."""
    rec = _smoothness(series.recorded_steering, ts)
    rep = _smoothness(series.replayed_steering, ts)
    rec["mean_speed"] = float(np.mean(series.recorded_speed)) if series.time.size else math.nan
    rep["mean_speed"] = float(np.mean(series.replayed_speed)) if series.time.size else math.nan
    return [MetricDelta(name, unit, rec[name], rep[name]) for name, unit in METRIC_UNITS.items()]


def max_abs_differences(series: CommandSeries) -> dict[str, float]:
    """max |replayed - recorded| of steering [rad] and speed [m/s] (NaN for empty series)."""
    if not series.time.size:
        return {"steering": math.nan, "speed": math.nan}
    return {
        "steering": float(np.max(np.abs(series.replayed_steering - series.recorded_steering))),
        "speed": float(np.max(np.abs(series.replayed_speed - series.recorded_speed))),
    }
