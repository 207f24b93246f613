"""A CAN log grouped by sample, as a receiver sees it: every frame through the codec's E2E and
DBC checks (``Codec.decode``), inputs and answers joined by sample k, every defect counted.

A log of ``canloop run`` holds, per sample k, the plant side (BenchControl, 3 pose and 3
reference frames, counter k mod 16) and the controller's answer (ControlCommand and two
diagnostics frames, same counter). ``sample_table`` serves the recorded log and a replayed one
alike; ``plant_side`` is what a controller receives of a log.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

import can

from can_bridge.codec import (
    Authenticator,
    BenchState,
    Codec,
    CommandSample,
    ControlMode,
    Decoded,
    Rejection,
    RunState,
    SampleAssembler,
    SampleKind,
)
from can_bridge.logs import MAX_EXAMPLES
from can_bridge.session import AGE_SIGNAL, ID_SIGNAL, SESSION_MESSAGE, SessionReport

ANSWER_KINDS = (SampleKind.COMMAND, SampleKind.DIAGNOSTICS)
"""What the controller sends; every other frame of the log is the plant side (its inputs)."""

CONTROLLER_NODE = "Controller"
"""The DBC node whose frames are the answers (``answer_frame_ids``)."""

CONTROLLER_REPLACED = "controller_replaced"
"""Defect: the log's ControllerSession frames show another controller (or a restart) mid-run."""

ANSWER_LOOKBACK = 16
"""An answer belongs to one of the last 16 samples: the alive counter repeats after 16."""

REPLAYED_MAX_DELTA = 15
"""Largest alive-counter step accepted in a replayed log (see ``replayed_table``)."""





@dataclass
class SampleRecord:
    """Sample k of a log: its inputs (complete or not) and the answer frames it got."""

    index: int
    time: float
    counter: int
    inputs: bool = False
    command: can.Message | None = None
    command_value: CommandSample | None = None
    diagnostics: tuple[can.Message, ...] | None = None
    diagnostics_value: dict[str, float] | None = None


@dataclass
class SampleTable:
    """A log grouped by sample, with every check that failed counted by reason."""

    samples: list[SampleRecord]
    defects: Counter[str]
    examples: dict[str, list[str]]
    frames: int
    accepted: int
    finished: bool
    has_bench_control: bool
    sample_period: float | None
    sessions: SessionReport = field(default_factory=SessionReport)
    """The controller identities the log's ControllerSession frames announce."""

    def by_index(self) -> dict[int, SampleRecord]:
        return {record.index: record for record in self.samples}


class _TableBuilder:
    """Walks a frame sequence once, like a receiver would (stateful E2E checks)."""

    def __init__(self, codec: Codec) -> None:
        self.codec = codec
        self.assembler = SampleAssembler(codec)
        self.records: list[SampleRecord] = []
        self.indices: set[int] = set()
        self.current: SampleRecord | None = None
        self.pose_counter: int | None = None
        self.reference_counter: int | None = None
        self.pose_time = 0.0
        self.defects: Counter[str] = Counter()
        self.examples: dict[str, list[str]] = {}
        self.finished = False
        self.has_bench = False
        self.sessions = SessionReport()
        self.sample_period: float | None = None
        self.last_frame: dict[int, can.Message] = {}
        """The last frame of each id that passed its checks (a secured frame is accepted only
        when its authenticator PDU arrives: ``raw`` keeps the secured frame itself)."""
        self.raw: dict[str, can.Message] = {}
        """The last accepted frame of each message: the frames of a sample just completed."""

    def note(self, reason: str, detail: str) -> None:
        self.defects[reason] += 1
        kept = self.examples.setdefault(reason, [])
        if len(kept) < MAX_EXAMPLES:
            kept.append(detail)

    def add(self, msg: can.Message) -> None:
        decoded = self.codec.decode(msg)
        if isinstance(decoded, Rejection):
            self.note(decoded.reason.value, f"t = {decoded.timestamp:.3f} s: {decoded.detail}")
            return
        self.last_frame[msg.arbitration_id] = msg
        if not isinstance(decoded, Decoded):
            return  # a secured frame awaiting its authenticator PDU, or an unverified PDU
        self.raw[decoded.message_name] = self.last_frame[decoded.frame_id]
        if self.codec.kind_of(decoded.message_name) is None:
            if decoded.message_name == SESSION_MESSAGE:  # who answered (can_bridge/session.py)
                sample = self.current.index if self.current is not None else len(self.records)
                line = self.sessions.announce(int(decoded.signals[ID_SIGNAL]),
                                              int(decoded.signals[AGE_SIGNAL]), sample)
                if line is not None:
                    self.note(CONTROLLER_REPLACED, f"t = {decoded.timestamp:.3f} s: {line}")
            return
        sample = self.assembler.add(decoded)
        if sample is None:
            return
        if sample.kind is SampleKind.BENCH:
            self._bench(sample.value, sample.counter, sample.timestamp)  # type: ignore[arg-type]
        elif sample.kind is SampleKind.POSE:
            self.pose_counter, self.pose_time = sample.counter, sample.timestamp
        elif sample.kind is SampleKind.REFERENCE:
            self.reference_counter = sample.counter
        else:
            self._answer(sample.kind, sample.counter, sample.value, sample.timestamp)
            return
        if self.pose_counter is not None and self.pose_counter == self.reference_counter:
            self._inputs_complete(self.pose_counter, max(self.pose_time, sample.timestamp))
            self.pose_counter = self.reference_counter = None

    def _bench(self, state: BenchState, counter: int, timestamp: float) -> None:
        self.has_bench = True
        self.sample_period = state.sample_period
        if state.run_state in (RunState.FINISHED, RunState.ABORTED):
            self.finished = True
            return
        if state.run_state is not RunState.RUNNING:
            return
        if state.sample_index in self.indices:
            self.note("duplicate_sample", f"BenchControl announces sample {state.sample_index} "
                      "twice")  # fmt: skip
            return
        self.current = self._open(state.sample_index, timestamp, counter)

    def _open(self, index: int, timestamp: float, counter: int) -> SampleRecord:
        record = SampleRecord(index, timestamp, counter)
        self.records.append(record)
        self.indices.add(index)
        return record

    def _inputs_complete(self, counter: int, timestamp: float) -> None:
        record = self.current
        if record is None or record.counter != counter or record.inputs:
            index = self.records[-1].index + 1 if self.records else 0  # no BenchControl
            while index in self.indices:
                index += 1
            record = self._open(index, timestamp, counter)
        record.inputs = True

    def _answer(self, kind: SampleKind, counter: int, value: object, timestamp: float) -> None:
        frames = tuple(self.raw[name] for name in self.codec.messages_of(kind))
        for record in reversed(self.records[-ANSWER_LOOKBACK:]):
            if record.counter != counter:
                continue
            if kind is SampleKind.COMMAND and record.command is None:
                assert isinstance(value, CommandSample)
                record.command, record.command_value = frames[0], value
                return
            if kind is SampleKind.DIAGNOSTICS and record.diagnostics is None:
                record.diagnostics, record.diagnostics_value = frames, value  # type: ignore
                return
            break
        what = "command" if kind is SampleKind.COMMAND else "diagnostics"
        if isinstance(value, CommandSample) and value.mode is ControlMode.SAFE_STOP:
            self.note("safe_stop_command", f"t = {timestamp:.3f} s: a SAFE_STOP command "
                      "(controller watchdog) answers no input sample")  # fmt: skip
        else:
            self.note("orphan_answer", f"t = {timestamp:.3f} s: {what} with counter {counter} "
                      "answers no sample of the log")  # fmt: skip


def sample_table(frames: Iterable[can.Message], codec: Codec | None = None) -> SampleTable:
    """Check every frame (E2E, DBC) and group the log by sample, counting every defect.

    Samples are opened by BenchControl(k, RUNNING); a log without BenchControl numbers its
    complete input samples 0, 1, ... An answer joins the newest of the last 16 samples with its
    alive counter that has no answer of its kind yet.
    """
    builder = _TableBuilder(codec if codec is not None else Codec())
    count = 0
    for msg in frames:
        count += 1
        builder.add(msg)
    for kind, lost in builder.assembler.incomplete.items():
        builder.note(f"incomplete_{kind.value}", f"{lost} {kind.value} sample(s) lack a frame")
    for kind in builder.assembler.pending_kinds():
        builder.note(f"incomplete_{kind.value}", f"the log ends inside a {kind.value} sample")
    for record in builder.records:
        if not record.inputs:
            builder.note("incomplete_inputs", f"sample {record.index}: pose or reference "
                         "incomplete")  # fmt: skip
    return SampleTable(
        samples=builder.records, defects=builder.defects, examples=builder.examples,
        frames=count, accepted=sum(builder.codec.accepted.values()),
        finished=builder.finished, has_bench_control=builder.has_bench,
        sample_period=builder.sample_period, sessions=builder.sessions,
    )  # fmt: skip


def replayed_table(frames: Iterable[can.Message],
                   authenticator: Authenticator | None = None) -> SampleTable:  # fmt: skip
    """``sample_table`` of a replayed log: alive-counter gaps accepted (any step but 0).

    The replaying controller decided for itself which samples it could answer; a sample it
    could not answer leaves a gap in its answers' counters, which must not also reject the
    next answer (the recorded log keeps the strict check: that is what the plant saw).
    ``authenticator``: verify the SecOC PDUs too (the replay's own key).
    """
    codec = Codec(max_delta_counter=REPLAYED_MAX_DELTA, authenticator=authenticator)
    return sample_table(frames, codec)


def answer_frame_ids(codec: Codec) -> frozenset[int]:
    """Frame ids the controller sends (ControlCommand, diagnostics, ControllerSession and their
    authenticator PDUs): every message the DBC's ``Controller`` node sends."""
    return frozenset(m.frame_id for m in codec.db.messages if CONTROLLER_NODE in m.senders)


def plant_side(frames: Iterable[can.Message], codec: Codec | None = None) -> list[can.Message]:
    """The frames a controller receives: everything but its own answers (foreign ids kept)."""
    answers = answer_frame_ids(codec if codec is not None else Codec())
    return [
        msg for msg in frames
        if msg.is_extended_id or msg.is_error_frame or msg.arbitration_id not in answers
    ]  # fmt: skip
