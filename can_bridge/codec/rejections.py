"""Why a received frame never reached a controller: reasons, one rejection, the counts."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from enum import StrEnum


class RejectReason(StrEnum):
    """Why a received frame never reached a controller (in the order the checks run)."""

    ERROR_FRAME = "error_frame"
    REMOTE = "remote"
    FD = "fd"
    EXTENDED_ID = "extended_id"
    UNKNOWN_ID = "unknown_id"
    LENGTH = "length"
    CRC = "crc"
    RANGE = "range"
    UNAUTHENTICATED = "unauthenticated"
    MAC = "mac"
    FRESHNESS = "freshness"
    COUNTER = "counter"


@dataclass(slots=True)
class Rejection:
    """A rejected frame: the reason, the frame id and a one-line detail (read-only)."""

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
