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
        except ImportError as error:  # .mf4 without asammdf
            raise CanloopError(f"cannot record to {path}: {error}") from None
        except (ValueError, OSError) as error:
            raise CanloopError(f"cannot record to {path}: {error}") from None
        self.path = path
        self.bus = bus
        self.frames = 0
        self.tx_ids = plant_frame_ids() if tx_ids is None else tx_ids

    def drain(self, timeout: float = 0.0) -> int:
        """Write every frame waiting on the bus (waiting up to ``timeout`` for the first)."""
        count = 0
        msg = self.bus.recv(timeout)
        while msg is not None:
            msg.is_rx = msg.arbitration_id not in self.tx_ids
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
