"""Building python-can frames quickly: the codec, the candump reader and the virtual bus
make one ``can.Message`` per frame.

``can.Message.__init__`` parses 13 keyword arguments and converts ``data``, and ``copy.copy``
goes through ``__reduce_ex__``; ``frame`` sets the slots directly, three to four times faster.
It is used only if ``can.Message`` has exactly the slots this module knows (checked at import,
so a python-can release that adds one falls back to the constructor and ``copy.copy``); tests
hold both ways equal attribute by attribute.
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


def _frame(arbitration_id: int, dlc: int, data: bytearray, timestamp: float = 0.0,
           channel: str | int | None = None, is_rx: bool = True, is_extended_id: bool = False,
           is_remote_frame: bool = False, is_error_frame: bool = False, is_fd: bool = False,
           bitrate_switch: bool = False, error_state_indicator: bool = False) -> can.Message:
    """``can.Message(...)`` with these arguments, ``data`` (a bytearray) kept as its data."""
    frame = _new(_Message)
    frame.timestamp = timestamp
    frame.arbitration_id = arbitration_id
    frame.is_extended_id = is_extended_id
    frame.is_remote_frame = is_remote_frame
    frame.is_error_frame = is_error_frame
    frame.channel = channel
    frame.is_fd = is_fd
    frame.is_rx = is_rx
    frame.bitrate_switch = bitrate_switch
    frame.error_state_indicator = error_state_indicator
    frame.data = data
    frame.dlc = dlc
    return frame


def _constructed(arbitration_id: int, dlc: int, data: bytearray, timestamp: float = 0.0,
                 channel: str | int | None = None, is_rx: bool = True, **flags: bool,
                 ) -> can.Message:  # fmt: skip
    return can.Message(timestamp=timestamp, arbitration_id=arbitration_id, dlc=dlc, data=data,
                       channel=channel, is_rx=is_rx, **{"is_extended_id": False, **flags})


FAST = frozenset(getattr(can.Message, "__slots__", ())) == KNOWN_SLOTS
frame = _frame if FAST else _constructed


def new_frame(arbitration_id: int, dlc: int, payload: bytes,
              timestamp: float = 0.0) -> can.Message:  # fmt: skip
    """A classic 11-bit data frame, as ``can.Message(timestamp=..., arbitration_id=...,
    is_extended_id=False, dlc=dlc, data=payload)`` builds it."""
    return frame(arbitration_id, dlc, bytearray(payload), timestamp)


def read_frame(arbitration_id: int, dlc: int, payload: bytearray, timestamp: float,
               channel: str | int, is_rx: bool) -> can.Message:  # fmt: skip
    """A classic 11-bit data frame as python-can's candump reader builds it."""
    return frame(arbitration_id, dlc, payload, timestamp, channel, is_rx)


def copy_frame(msg: can.Message) -> can.Message:
    """A shallow copy of ``msg`` (the payload shared), as ``copy.copy`` makes it."""
    if not FAST:
        return copy.copy(msg)
    return _frame(msg.arbitration_id, msg.dlc, msg.data, msg.timestamp, msg.channel, msg.is_rx,
                  msg.is_extended_id, msg.is_remote_frame, msg.is_error_frame, msg.is_fd,
                  msg.bitrate_switch, msg.error_state_indicator)
