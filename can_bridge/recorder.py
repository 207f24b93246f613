"""Records every frame on the bus to a log file chosen by suffix (python-can writers).

candump ``.log`` by default (it keeps simulated timestamps as they are); ``.blf``/``.asc`` and
the other python-can formats by suffix. The writer is always stopped -- on normal end, on
errors and on SIGINT/SIGTERM (taken between samples, core.interrupts) -- because python-can's
BLF/ASC writers lose their tail otherwise.
"""

from __future__ import annotations

from pathlib import Path
from types import TracebackType

import can

from core.errors import CanloopError
from core.interrupts import shielded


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

    def drain(self, timeout: float = 0.0) -> int:
        """Write every frame waiting on the bus (waiting up to ``timeout`` for the first)."""
        count = 0
        msg = self.bus.recv(timeout)
        while msg is not None:
            self.writer.on_message_received(msg)
            count += 1
            msg = self.bus.recv(0.0)
        self.frames += count
        return count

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
