"""Bus load of classic CAN frames at a given bitrate, with worst-case bit stuffing."""

from __future__ import annotations

from collections.abc import Iterable

import can


def frame_bits(dlc: int, extended: bool = False) -> int:
    """Bits on the wire of one classic data frame, worst-case stuffing, interframe space incl.

    Standard frame: SOF 1 + id 11 + RTR 1 + IDE 1 + r0 1 + DLC 4 + data 8n + CRC 15 = 34 + 8n
    stuffable bits, then CRC delimiter 1 + ACK 2 + EOF 7 + IFS 3 = 13 fixed bits. Extended adds
    SRR 1 + IDE... id 18 + r1 1 (20 bits). Worst-case stuffing adds floor((stuffable - 1) / 4).
    """
    if not 0 <= dlc <= 8:
        raise ValueError(f"classic CAN DLC must be 0..8, got {dlc}")
    stuffable = 34 + 8 * dlc + (20 if extended else 0)
    return stuffable + 13 + (stuffable - 1) // 4


def bus_load(frames: Iterable[can.Message], duration: float, bitrate: int = 500_000) -> float:
    """Share of the bus (0..1) the frames occupy over ``duration`` seconds."""
    if duration <= 0:
        raise ValueError("duration must be positive")
    bits = sum(frame_bits(f.dlc, f.is_extended_id) for f in frames)
    return bits / (duration * bitrate)
