"""Building python-can frames quickly: the codec makes one ``can.Message`` per frame.

``can.Message.__init__`` parses 13 keyword arguments and converts ``data``; for the frames the
codec builds (classic, 11-bit, data frame, payload already bytes) ``new_frame`` sets the same
slots directly, about three times faster. It is used only if ``can.Message`` has exactly the
slots this module knows (checked at import, so a python-can release that adds one falls back
to the constructor); a test holds both ways equal attribute by attribute.
"""

from __future__ import annotations

import copy

import can

KNOWN_SLOTS = frozenset({
    "__weakref__", "arbitration_id", "bitrate_switch", "channel", "data", "dlc",
    "error_state_indicator", "is_error_frame", "is_extended_id", "is_fd", "is_remote_frame",
    "is_rx", "timestamp",
})  # fmt: skip

_Message = can.Message
_new = object.__new__


def _new_frame(arbitration_id: int, dlc: int, payload: bytes,
               timestamp: float = 0.0) -> can.Message:  # fmt: skip
    """A classic 11-bit data frame, as ``can.Message(timestamp=..., arbitration_id=...,
    is_extended_id=False, dlc=dlc, data=payload)`` builds it."""
    frame = _new(_Message)
    frame.timestamp = timestamp
    frame.arbitration_id = arbitration_id
    frame.is_extended_id = False
    frame.is_remote_frame = False
    frame.is_error_frame = False
    frame.channel = None
    frame.is_fd = False
    frame.is_rx = True
    frame.bitrate_switch = False
    frame.error_state_indicator = False
    frame.data = bytearray(payload)
    frame.dlc = dlc
    return frame


def _constructed_frame(arbitration_id: int, dlc: int, payload: bytes,
                       timestamp: float = 0.0) -> can.Message:  # fmt: skip
    return can.Message(timestamp=timestamp, arbitration_id=arbitration_id, is_extended_id=False,
                       dlc=dlc, data=payload)  # fmt: skip


FAST = frozenset(getattr(can.Message, "__slots__", ())) == KNOWN_SLOTS
new_frame = _new_frame if FAST else _constructed_frame


def _copied_frame(msg: can.Message) -> can.Message:
    """A shallow copy of ``msg`` (the payload shared), as ``copy.copy`` makes it."""
    frame = _new(_Message)
    frame.timestamp = msg.timestamp
    frame.arbitration_id = msg.arbitration_id
    frame.is_extended_id = msg.is_extended_id
    frame.is_remote_frame = msg.is_remote_frame
    frame.is_error_frame = msg.is_error_frame
    frame.channel = msg.channel
    frame.is_fd = msg.is_fd
    frame.is_rx = msg.is_rx
    frame.bitrate_switch = msg.bitrate_switch
    frame.error_state_indicator = msg.error_state_indicator
    frame.data = msg.data
    frame.dlc = msg.dlc
    return frame


copy_frame = _copied_frame if FAST else copy.copy
"""A shallow copy of a frame: slot by slot when ``can.Message`` has the known slots (about
four times faster than ``copy.copy``, which goes through ``__reduce_ex__``)."""


def _read_frame(arbitration_id: int, dlc: int, payload: bytearray, timestamp: float,
                channel: str | int, is_rx: bool) -> can.Message:  # fmt: skip
    """A classic 11-bit data frame as python-can's candump reader builds it (``can.Message``
    with these arguments, ``payload`` kept as the frame's data)."""
    frame = _new(_Message)
    frame.timestamp = timestamp
    frame.arbitration_id = arbitration_id
    frame.is_extended_id = False
    frame.is_remote_frame = False
    frame.is_error_frame = False
    frame.channel = channel
    frame.is_fd = False
    frame.is_rx = is_rx
    frame.bitrate_switch = False
    frame.error_state_indicator = False
    frame.data = payload
    frame.dlc = dlc
    return frame


def _constructed_read_frame(arbitration_id: int, dlc: int, payload: bytearray, timestamp: float,
                            channel: str | int, is_rx: bool) -> can.Message:  # fmt: skip
    return can.Message(timestamp=timestamp, arbitration_id=arbitration_id, is_extended_id=False,
                       is_remote_frame=False, is_fd=False, is_rx=is_rx, bitrate_switch=False,
                       error_state_indicator=False, dlc=dlc, data=payload, channel=channel)


read_frame = _read_frame if FAST else _constructed_read_frame
