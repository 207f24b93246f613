"""CAN log replay: the recorded inputs of a bus log into a fresh controller, its answers out.

A log of ``canloop run`` holds, per sample k, the plant side (BenchControl, 3 pose and 3
reference frames, counter k mod 16) and the controller's answer (ControlCommand and two
diagnostics frames, same counter). Replay keeps the plant side and asks a controller again:

    read_log(path)                 python-can reader by suffix -> frames + read defects
    replay_offline(frames, ...)    a fresh ControllerNode answers each input sample, in log
                                   order, as fast as possible (deterministic)
    replay_onto(frames, bus, ...)  the plant side played onto a live bus with the recorded
                                   timing (can.MessageSync); a running controller answers
    sample_table(frames)           E2E checks (Codec.decode) and grouping by sample k, for the
                                   recorded log and for the replayed one alike

``can_bridge.compare`` then compares the two tables sample by sample. Nothing here raises on a
bad log: every defect is counted by reason, so the caller can say what it cannot trust.
"""

from __future__ import annotations

import io
import threading
import time
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import can

from can_bridge.codec import (
    BenchState,
    Codec,
    CommandSample,
    ControlMode,
    Rejection,
    RunState,
    SampleAssembler,
    SampleKind,
)
from can_bridge.controller_node import ControllerNode
from canloop.errors import CanloopError
from controllers.registry import Controller

ANSWER_KINDS = (SampleKind.COMMAND, SampleKind.DIAGNOSTICS)
"""What the controller sends; every other frame of the log is the plant side (its inputs)."""

ANSWER_LOOKBACK = 16
"""An answer belongs to one of the last 16 samples: the alive counter repeats after 16."""

REPLAYED_MAX_DELTA = 15
"""Largest alive-counter step accepted in a replayed log (see ``replayed_table``)."""

TEXT_CANDUMP_SUFFIX = ".log"
MAX_EXAMPLES = 5
"""One-line details kept per defect reason (the counts are always complete)."""

CAPTURE_POLL = 0.02  # s: receive timeout of the capture thread
SETTLE_QUIET = 0.5  # s without a frame after the last input: the controller has answered
SETTLE_LIMIT = 10.0  # s: longest wait for the last answers


class ReadDefect:
    """Reasons of read problems (strings, so they share one namespace with rejections)."""

    CORRUPT_LINE = "corrupt_line"
    READ_ERROR = "read_error"
    TRUNCATED = "truncated"


@dataclass
class LogFrames:
    """The frames of one log and what went wrong while reading it."""

    path: Path
    frames: list[can.Message]
    defects: Counter[str] = field(default_factory=Counter)
    examples: dict[str, list[str]] = field(default_factory=dict)

    def note(self, reason: str, detail: str) -> None:
        self.defects[reason] += 1
        kept = self.examples.setdefault(reason, [])
        if len(kept) < MAX_EXAMPLES:
            kept.append(detail)


def _parse_candump_line(line: str) -> can.Message | None:
    """One candump -L line through python-can's own parser (None for a blank line)."""
    messages = list(can.io.CanutilsLogReader(io.StringIO(line)))
    return messages[0] if messages else None


def _read_candump(path: Path, log: LogFrames) -> None:
    """candump text: python-can's reader, line by line after the first bad line."""
    try:
        text = path.read_text(encoding="ascii")
    except UnicodeDecodeError as error:
        log.note(ReadDefect.READ_ERROR, f"not a text log: {error.reason} at byte {error.start}")
        return
    except OSError as error:
        raise CanloopError(f"{path}: cannot read ({error.strerror or error})") from None
    try:  # fast path: the whole file at once
        log.frames.extend(can.io.CanutilsLogReader(io.StringIO(text)))
    except (ValueError, IndexError):
        log.frames.clear()
        for number, line in enumerate(text.splitlines(), start=1):
            try:
                message = _parse_candump_line(line)
            except (ValueError, IndexError) as error:
                log.note(ReadDefect.CORRUPT_LINE, f"line {number}: {line[:60]!r} ({error})")
                continue
            if message is not None:
                log.frames.append(message)
    if text and not text.endswith("\n"):
        lines = text.count("\n") + 1
        log.note(ReadDefect.TRUNCATED, f"line {lines} (the last) has no end of line")


def _read_generic(path: Path, log: LogFrames) -> None:
    """Any other python-can format; an exception ends the reading and is recorded."""
    try:
        reader = can.LogReader(str(path))
    except ValueError as error:
        raise CanloopError(f"{path}: {error}") from None
    except Exception as error:  # python-can's readers raise many types on a broken header
        log.note(ReadDefect.READ_ERROR, f"cannot open: {type(error).__name__}: {error}")
        return
    try:
        for message in reader:
            log.frames.append(message)
    except Exception as error:  # a broken object/line: keep what was read, say where
        log.note(ReadDefect.READ_ERROR,
                 f"after {len(log.frames)} frames: {type(error).__name__}: {error}")  # fmt: skip
    finally:
        reader.stop()
    announced = getattr(reader, "object_count", None)  # BLF: the header's object count
    if isinstance(announced, int) and announced > len(log.frames):
        log.note(ReadDefect.TRUNCATED,
                 f"header announces {announced} objects, {len(log.frames)} read")  # fmt: skip


def read_log(path: str | Path) -> LogFrames:
    """All frames of a log python-can reads (suffix picks the reader: .log, .blf, .asc, ...).

    Corrupt candump lines are skipped and counted; any other reader error ends the reading
    (counted). CanloopError only if the file is missing or its format unknown.
    """
    path = Path(path)
    if not path.is_file():
        raise CanloopError(f"{path}: no such log file")
    log = LogFrames(path, [])
    if path.suffix.lower() == TEXT_CANDUMP_SUFFIX:
        _read_candump(path, log)
    else:
        _read_generic(path, log)
    return log


# --- grouping by sample -----------------------------------------------------------------------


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
        self.sample_period: float | None = None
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
        self.raw[decoded.message_name] = msg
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
        sample_period=builder.sample_period,
    )  # fmt: skip


def replayed_table(frames: Iterable[can.Message]) -> SampleTable:
    """``sample_table`` of a replayed log: alive-counter gaps accepted (any step but 0).

    The replaying controller decided for itself which samples it could answer; a sample it
    could not answer leaves a gap in its answers' counters, which must not also reject the
    next answer (the recorded log keeps the strict check: that is what the plant saw).
    """
    return sample_table(frames, Codec(max_delta_counter=REPLAYED_MAX_DELTA))


def answer_frame_ids(codec: Codec) -> frozenset[int]:
    """Frame ids the controller sends (ControlCommand and the diagnostics)."""
    return frozenset(
        codec.message(name).frame_id for kind in ANSWER_KINDS for name in codec.messages_of(kind)
    )


def plant_side(frames: Iterable[can.Message], codec: Codec | None = None) -> list[can.Message]:
    """The frames a controller receives: everything but its own answers (foreign ids kept)."""
    answers = answer_frame_ids(codec if codec is not None else Codec())
    return [
        msg for msg in frames
        if msg.is_extended_id or msg.is_error_frame or msg.arbitration_id not in answers
    ]  # fmt: skip


# --- replay -------------------------------------------------------------------------------------


@dataclass
class OfflineReplay:
    """The replayed log (the plant side with the fresh controller's answers interleaved)."""

    frames: list[can.Message]
    controller_samples: int
    controller_errors: list[str]


def replay_offline(
    frames: Sequence[can.Message], controller: Controller, ts: float
) -> OfflineReplay:
    """Feed the plant side of ``frames`` into a fresh ControllerNode, in recorded order.

    Each answer is inserted right after the input frame that completed its sample, as on a
    live bus; deterministic and as fast as the law runs (no clock, hence no watchdog).
    """
    if not ts > 0.0:
        raise ValueError(f"sample period must be positive, got {ts!r}")
    replayed: list[can.Message] = []
    node = ControllerNode(controller, replayed.append, ts)
    for msg in plant_side(frames, node.codec):
        replayed.append(msg)
        try:
            node.on_message_received(msg)
        except Exception as error:  # a raising law must not end the replay silently
            node.on_error(error)
    return OfflineReplay(replayed, node.stats.samples, node.stats.listener_errors)


def _outgoing(msg: can.Message, timestamp: float) -> can.Message:
    """A copy to send: the recorded channel name is the recording bus's, not ours."""
    return can.Message(
        timestamp=timestamp, arbitration_id=msg.arbitration_id, is_extended_id=msg.is_extended_id,
        is_remote_frame=msg.is_remote_frame, is_error_frame=msg.is_error_frame, is_fd=msg.is_fd,
        dlc=msg.dlc, data=msg.data, is_rx=False,
    )  # fmt: skip


def replay_onto(
    frames: Sequence[can.Message],
    player: can.BusABC,
    capture: can.BusABC,
    *,
    speed: float = 1.0,
    settle_quiet: float = SETTLE_QUIET,
    settle_limit: float = SETTLE_LIMIT,
) -> list[can.Message]:
    """Play the plant side of ``frames`` onto ``player`` with the recorded timing; return
    everything ``capture`` (a second bus on the same channel) saw, in bus order.

    Timing: can.MessageSync on the recorded timestamps divided by ``speed`` (gap-based, so
    sim-time logs starting at 0 play as well). After the last frame, capture continues until
    the bus is quiet for ``settle_quiet`` s (at most ``settle_limit`` s).
    """
    if not speed > 0.0:
        raise ValueError(f"speed must be positive, got {speed!r}")
    inputs = [_outgoing(msg, msg.timestamp / speed) for msg in plant_side(frames)]
    captured: list[can.Message] = []
    stop = threading.Event()
    last_arrival = [time.monotonic()]

    def receive() -> None:
        while not stop.is_set():
            msg = capture.recv(CAPTURE_POLL)
            if msg is not None:
                captured.append(msg)
                last_arrival[0] = time.monotonic()

    worker = threading.Thread(target=receive, name="replay-capture", daemon=True)
    worker.start()
    try:
        for msg in can.MessageSync(inputs, timestamps=True):
            player.send(msg)
        deadline = time.monotonic() + settle_limit
        while time.monotonic() < deadline:
            if time.monotonic() - last_arrival[0] >= settle_quiet:
                break
            time.sleep(CAPTURE_POLL)
    finally:
        stop.set()
        worker.join(5.0)
    return captured
