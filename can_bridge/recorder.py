"""Records every frame on the bus to a log file chosen by suffix (python-can writers).

candump ``.log`` by default (it keeps simulated timestamps as they are); ``.blf``, ``.asc`` and
ASAM MDF4 ``.mf4`` (python-can's MF4 writer, through ``asammdf``) by suffix. The log is the
plant side's view: frames the plant sends (the DBC's PlantGateway and ReferenceSource
messages) are marked Tx, everything else (the controller's answers, foreign traffic) Rx.
The writer is always stopped -- on normal end, on
errors and on SIGINT/SIGTERM (taken between samples, core.interrupts) -- because python-can's
BLF/ASC writers lose their tail otherwise.
"""

from __future__ import annotations

import time
from pathlib import Path
from types import TracebackType

import can

from core.errors import CanloopError
from core.interrupts import shielded

#: DBC nodes whose frames are the plant side's own (Tx in its log).
PLANT_NODES = frozenset({"PlantGateway", "ReferenceSource"})


def plant_frame_ids() -> frozenset[int]:
    """Frame ids the plant side transmits, from the DBC's senders."""
    from dbc import load_database

    return frozenset(m.frame_id for m in load_database().messages
                     if PLANT_NODES.intersection(m.senders))  # fmt: skip


class BusRecorder:
    """Context manager: drain ``bus`` into a python-can writer for ``path``; frames with an id
    in ``tx_ids`` (default: the plant's, ``plant_frame_ids``) are logged as Tx."""

    def __init__(self, path: Path, bus: can.BusABC, tx_ids: frozenset[int] | None = None) -> None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = can.Logger(str(path))
        except (ImportError, NotImplementedError) as error:  # .mf4 without asammdf
            raise CanloopError(f"cannot record to {path}: {error}") from None
        except (ValueError, OSError) as error:
            raise CanloopError(f"cannot record to {path}: {error}") from None
        self.path = path
        self.bus = bus
        self.frames = 0
        self.tx_ids = plant_frame_ids() if tx_ids is None else tx_ids

    def drain(self, timeout: float = 0.0, budget: float | None = None) -> int:
        """Write every frame waiting on the bus (waiting up to ``timeout`` for the first).

        ``budget``: stop after that many seconds of wall clock even if frames keep coming
        (a flood must not freeze the caller's loop); the rest waits in the receive queue,
        and whatever overflows it is counted (``dropped``), never lost silently.
        """
        count = 0
        deadline = None if budget is None else time.perf_counter() + budget
        msg = self.bus.recv(timeout)
        while msg is not None:
            msg.is_rx = msg.arbitration_id not in self.tx_ids
            self.writer.on_message_received(msg)
            count += 1
            if deadline is not None and not count % 16 and time.perf_counter() > deadline:
                break
            msg = self.bus.recv(0.0)
        self.frames += count
        return count

    def dropped_frames(self) -> dict[str, int | None]:
        """Frames lost before they could be written, by receive socket."""
        return {"recorder": self.dropped}

    @property
    def dropped(self) -> int | None:
        """Frames the recording bus lost before they could be written (None: unknown)."""
        from can_bridge.bus import dropped_frames

        return dropped_frames(self.bus)

    def settle(self, quiet: float = 0.05, limit: float = 2.0) -> None:
        """Drain until the bus has been quiet for ``quiet`` seconds (frames still in flight)."""
        waited = 0.0
        while waited < limit and self.drain(quiet):
            waited += quiet

    def __enter__(self) -> BusRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        with shielded():  # a signal must not cut the log's tail (BLF/ASC/MF4 lose it)
            try:
                self.drain()
            finally:
                self.writer.stop()


class SplitRecorder(BusRecorder):
    """A recorder whose bench frames cannot be lost to a flood of other frames.

    ``bench_bus`` is filtered to the DBC's ids (kernel filter on SocketCAN): a babbling node on
    a foreign id never fills its queue, so every bench frame reaches the log. ``bus``
    contributes every *other* frame (``can_bridge.bus.open_foreign_bus`` filters the DBC's ids
    out; copies of bench frames on an unfiltered bus are skipped here); under a flood it
    overflows, counted as ``recorder_foreign``. Each drain writes its
    batch in kernel-timestamp order (stable: in lockstep the bench frames keep their order);
    under a flood, foreign frames read late may follow bench frames that are younger.
    """

    def __init__(self, path: Path, bus: can.BusABC, bench_bus: can.BusABC,
                 bench_ids: frozenset[int]) -> None:  # fmt: skip
        super().__init__(path, bus)
        self.bench_bus = bench_bus
        self.bench_ids = bench_ids

    def _is_bench(self, msg: can.Message) -> bool:
        return not msg.is_extended_id and msg.arbitration_id in self.bench_ids

    def drain(self, timeout: float = 0.0, budget: float | None = None) -> int:
        """Every waiting bench frame, then other frames for at most ``budget`` seconds."""
        deadline = None if budget is None else time.perf_counter() + budget
        batch: list[can.Message] = []
        msg = self.bench_bus.recv(timeout)
        while msg is not None:
            batch.append(msg)
            msg = self.bench_bus.recv(0.0)
        read = 0
        msg = self.bus.recv(0.0)
        while msg is not None:
            read += 1
            if not self._is_bench(msg):
                batch.append(msg)
            if deadline is not None and not read % 16 and time.perf_counter() > deadline:
                break
            msg = self.bus.recv(0.0)
        batch.sort(key=lambda m: m.timestamp)
        for frame in batch:
            frame.is_rx = frame.arbitration_id not in self.tx_ids
            self.writer.on_message_received(frame)
        self.frames += len(batch)
        return len(batch)

    def dropped_frames(self) -> dict[str, int | None]:
        from can_bridge.bus import dropped_frames

        return {"recorder": dropped_frames(self.bench_bus),
                "recorder_foreign": dropped_frames(self.bus)}  # fmt: skip
