"""Records every frame on the bus to a log file chosen by suffix (python-can writers).

candump ``.log`` by default (it keeps simulated timestamps as they are); ``.blf``/``.asc`` and
the other python-can formats by suffix. The writer is always stopped -- on normal end, on
errors and on SIGINT/SIGTERM (taken between samples, core.interrupts) -- because python-can's
BLF/ASC writers lose their tail otherwise.
"""

from __future__ import annotations

import time
from pathlib import Path
from types import TracebackType

import can

from core.errors import CanloopError


class BusRecorder:
    """Context manager: drain ``bus`` into a python-can writer for ``path``."""

    def __init__(self, path: Path, bus: can.BusABC) -> None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = can.Logger(str(path))
        except (ValueError, OSError) as error:
            raise CanloopError(f"cannot record to {path}: {error}") from None
        self.path = path
        self.bus = bus
        self.frames = 0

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
            self.writer.on_message_received(msg)
            count += 1
            if deadline is not None and not count % 16 and time.perf_counter() > deadline:
                break
            msg = self.bus.recv(0.0)
        self.frames += count
        return count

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
        try:
            self.drain()
        finally:
            self.writer.stop()
