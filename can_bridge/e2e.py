"""AUTOSAR E2E Profile 2 for classic CAN frames: CRC-8 in byte 0, alive counter in byte 1.

The CRC is cantools' own (``cantools.autosar.compute_profile2_crc``, as used by its
``apply_profile2_crc`` / ``check_profile2_crc``):
CRC-8/AUTOSAR (polynomial 0x2F) over bytes 1..n-1 of the payload followed by the one-byte
data ID of the message, written to byte 0. This module adds only what cantools leaves to the
receiver: the alive-counter check of Profile 2 (AUTOSAR E2E protocol specification,
E2E_P02Check), simplified to a per-frame-id state machine:

    delta = (received - last_valid) mod 16
    delta == 0                  -> REPEATED        (rejected, state kept)
    1 <= delta <= max_delta     -> OK / OK_SOME_LOST (accepted, delta - 1 frames lost)
    delta > max_delta           -> WRONG_SEQUENCE  (rejected, resynchronised to received)

The first frame of a frame id is accepted (INITIAL). After WRONG_SEQUENCE the tracker takes the
received counter as the new reference, so one lost burst costs one rejected frame per id, not
the rest of the run.
"""

from __future__ import annotations

from enum import Enum
from functools import lru_cache

from cantools.autosar import compute_profile2_crc

COUNTER_MODULUS = 16
"""Profile 2 alive counter: 4 bits, 0..15, wrapping 15 -> 0."""

MIN_PAYLOAD_LENGTH = 2
"""Profile 2 needs byte 0 (CRC) and byte 1 (counter)."""

DATA_ID_MAX = 0xFF
"""cantools appends the data ID as a single byte."""


class CounterStatus(Enum):
    """Outcome of the Profile 2 alive-counter check of one frame."""

    INITIAL = "initial"
    OK = "ok"
    OK_SOME_LOST = "ok_some_lost"
    REPEATED = "repeated"
    WRONG_SEQUENCE = "wrong_sequence"

    @property
    def accepted(self) -> bool:
        return self in (CounterStatus.INITIAL, CounterStatus.OK, CounterStatus.OK_SOME_LOST)


def _check_data_id(data_id: int) -> None:
    if isinstance(data_id, bool) or not isinstance(data_id, int):
        raise ValueError(f"E2E data ID must be an int, got {data_id!r}")
    if not 0 <= data_id <= DATA_ID_MAX:
        raise ValueError(f"E2E data ID {data_id} is outside 0..{DATA_ID_MAX}")


def _check_payload(payload: bytes | bytearray) -> None:
    if len(payload) < MIN_PAYLOAD_LENGTH:
        raise ValueError(
            f"E2E Profile 2 needs at least {MIN_PAYLOAD_LENGTH} bytes, got {len(payload)}"
        )


@lru_cache(maxsize=4096)
def _profile2_crc(protected: bytes, data_id: int) -> int:
    """cantools' Profile 2 CRC of bytes 1..n-1 (``protected``) and ``data_id``.

    Memoised: in an in-process bench the receiver checks exactly the bytes the sender just
    protected, so each frame's CRC is computed once (the CRC is pure Python in crccheck).
    """
    crc = compute_profile2_crc(b"\x00" + protected, data_id)
    if crc is None:  # cantools' own refusal; unreachable for >= 2 bytes
        raise ValueError("cantools refused to compute the E2E Profile 2 CRC")
    return crc


def protect(payload: bytes | bytearray, data_id: int) -> bytes:
    """Return ``payload`` with the Profile 2 CRC written to byte 0 (counter already in byte 1)."""
    _check_data_id(data_id)
    _check_payload(payload)
    body = bytes(payload[1:])
    return bytes([_profile2_crc(body, data_id)]) + body


def crc_ok(payload: bytes | bytearray, data_id: int) -> bool:
    """True when byte 0 of ``payload`` is the Profile 2 CRC for ``data_id``; False if too short."""
    _check_data_id(data_id)
    if len(payload) < MIN_PAYLOAD_LENGTH:
        return False
    return payload[0] == _profile2_crc(bytes(payload[1:]), data_id)


class CounterTracker:
    """Profile 2 alive-counter check, one state per key (the CAN frame id).

    max_delta: largest accepted counter step (1 = no frame may be lost; AUTOSAR's
    MaxDeltaCounter). ``frames_lost`` adds up the gaps of OK_SOME_LOST frames.
    """

    def __init__(self, max_delta: int = 1) -> None:
        if isinstance(max_delta, bool) or not isinstance(max_delta, int):
            raise ValueError(f"max_delta must be an int, got {max_delta!r}")
        if not 1 <= max_delta < COUNTER_MODULUS:
            raise ValueError(f"max_delta {max_delta} is outside 1..{COUNTER_MODULUS - 1}")
        self.max_delta = max_delta
        self.frames_lost = 0
        self._last_valid: dict[int, int] = {}

    def check(self, key: int, counter: int) -> CounterStatus:
        """Check the received ``counter`` of frame ``key`` and update its state."""
        if not 0 <= counter < COUNTER_MODULUS:
            raise ValueError(f"alive counter {counter} is outside 0..{COUNTER_MODULUS - 1}")
        last = self._last_valid.get(key)
        if last is None:
            self._last_valid[key] = counter
            return CounterStatus.INITIAL
        delta = (counter - last) % COUNTER_MODULUS
        if delta == 0:
            return CounterStatus.REPEATED
        self._last_valid[key] = counter
        if delta > self.max_delta:
            return CounterStatus.WRONG_SEQUENCE
        if delta == 1:
            return CounterStatus.OK
        self.frames_lost += delta - 1
        return CounterStatus.OK_SOME_LOST

    def reset(self, key: int | None = None) -> None:
        """Forget the state of ``key`` (or of every key): its next frame is INITIAL again."""
        if key is None:
            self._last_valid.clear()
        else:
            self._last_valid.pop(key, None)
