"""A fast reader of candump ``-L`` text logs, equal to python-can's ``CanutilsLogReader``.

Replaying a log spent a sixth of its time in python-can's reader (about 4 us a line: a
``str.split``, a per-byte ``int(..., 16)`` loop and ``can.Message.__init__``). This reader
takes the lines every bench log is made of -- ``(SECONDS.FRACTION) CHANNEL III#HEXDATA`` with an
optional `` R``/`` T`` direction, a 3-digit (11-bit) id and 0-8 data bytes -- with one regular
expression over the whole text, and builds their frames slot by slot. Every other line (an
extended id, CAN FD ``##``, a remote ``R`` frame, an error frame, tabs or several spaces, a
sign or an exponent in the timestamp, a corrupt line) goes to python-can's own parser, one
line at a time. So each line becomes exactly the frame python-can would make of it, or raises
exactly what python-can raises (``tests/test_candump_reader.py`` holds the two equal on every
golden log and on fuzzed lines).
"""

from __future__ import annotations

import io
import re

import can

from can_bridge.codec.frame import read_frame

_LINES = re.compile(
    r"^(?:\(([0-9]+\.[0-9]+)\) (\S+) ([0-9A-Fa-f]{3})#((?:[0-9A-Fa-f]{2}){0,8})(?: ([RrTt]))?"
    r"|(.*))$",
    re.MULTILINE,
)
"""Per line: a bench line -- timestamp, channel, 11-bit id, 0-8 data bytes, optional direction
(groups 1-5) -- or any other line (group 6, for python-can's parser)."""


def parse_line(line: str) -> can.Message | None:
    """One line through python-can's own candump parser (None for a blank line); raises what
    python-can raises for a line it cannot read (ValueError, IndexError)."""
    messages = list(can.io.CanutilsLogReader(io.StringIO(line)))
    return messages[0] if messages else None


def read_text(text: str) -> tuple[list[can.Message], list[tuple[int, str, Exception]]]:
    """The frames of candump ``text`` (as read in text mode: newlines are ``\\n``), in order,
    and (line number, line, python-can's error) of every line python-can cannot read."""
    body = text[:-1] if text.endswith("\n") else text  # the last newline starts no line
    frames: list[can.Message] = []
    errors: list[tuple[int, str, Exception]] = []
    append, fromhex = frames.append, bytearray.fromhex
    for number, (stamp, channel, frame_id, data, direction, other) in enumerate(
            _LINES.findall(body), start=1):  # fmt: skip
        if not stamp:  # not a bench line: python-can decides
            try:
                frame = parse_line(other)
            except (ValueError, IndexError) as error:
                errors.append((number, other, error))
                continue
            if frame is not None:
                append(frame)
            continue
        payload = fromhex(data)
        append(read_frame(int(frame_id, 16), len(payload), payload, float(stamp),
                          int(channel) if channel.isdigit() else channel,
                          not direction or direction in "Rr"))  # fmt: skip
    return frames, errors
