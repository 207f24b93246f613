"""Reading recorded CAN logs: python-can's reader chosen by suffix (candump ``.log``, ``.asc``,
``.blf``, ...), every frame kept in order and every unreadable line or record counted as a
defect, never raised (the caller says what it cannot trust).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import can

from can_bridge.candump import read_text
from core.errors import CanloopError

TEXT_CANDUMP_SUFFIX = ".log"
MAX_EXAMPLES = 5
"""One-line details kept per defect reason (the counts are always complete)."""



class ReadDefect:
    """Reasons of read problems (strings, so they share one namespace with rejections)."""

    CORRUPT_LINE = "corrupt_line"
    READ_ERROR = "read_error"
    TRUNCATED = "truncated"


@dataclass
class LogFrames:
    """The frames of one log and what went wrong while reading it."""

    path: Path
    frames: list[can.Message]
    defects: Counter[str] = field(default_factory=Counter)
    examples: dict[str, list[str]] = field(default_factory=dict)

    def note(self, reason: str, detail: str) -> None:
        self.defects[reason] += 1
        kept = self.examples.setdefault(reason, [])
        if len(kept) < MAX_EXAMPLES:
            kept.append(detail)


def _read_candump(path: Path, log: LogFrames) -> None:
    """candump text (``candump.read_text``: python-can's frames, faster); a line python-can
    cannot read is counted and skipped."""
    try:
        text = path.read_text(encoding="ascii")
    except UnicodeDecodeError as error:
        log.note(ReadDefect.READ_ERROR, f"not a text log: {error.reason} at byte {error.start}")
        return
    except OSError as error:
        raise CanloopError(f"{path}: cannot read ({error.strerror or error})") from None
    frames, errors = read_text(text)
    log.frames.extend(frames)
    for number, line, error in errors:
        log.note(ReadDefect.CORRUPT_LINE, f"line {number}: {line[:60]!r} ({error})")
    if text and not text.endswith("\n"):
        lines = text.count("\n") + 1
        log.note(ReadDefect.TRUNCATED, f"line {lines} (the last) has no end of line")


def _read_generic(path: Path, log: LogFrames) -> None:
    """Any other python-can format; an exception ends the reading and is recorded."""
    try:
        reader = can.LogReader(str(path))
    except ValueError as error:
        raise CanloopError(f"{path}: {error}") from None
    except Exception as error:  # python-can's readers raise many types on a broken header
        log.note(ReadDefect.READ_ERROR, f"cannot open: {type(error).__name__}: {error}")
        return
    try:
        for message in reader:
            log.frames.append(message)
    except Exception as error:  # a broken object/line: keep what was read, say where
        log.note(ReadDefect.READ_ERROR,
                 f"after {len(log.frames)} frames: {type(error).__name__}: {error}")  # fmt: skip
    finally:
        reader.stop()
    announced = getattr(reader, "object_count", None)  # BLF: the header's object count
    if isinstance(announced, int) and announced > len(log.frames):
        log.note(ReadDefect.TRUNCATED,
                 f"header announces {announced} objects, {len(log.frames)} read")  # fmt: skip


def read_log(path: str | Path) -> LogFrames:
    """All frames of a log python-can reads (suffix picks the reader: .log, .blf, .asc, ...).

    Corrupt candump lines are skipped and counted; any other reader error ends the reading
    (counted). CanloopError only if the file is missing or its format unknown.
    """
    path = Path(path)
    if not path.is_file():
        raise CanloopError(f"{path}: no such log file")
    log = LogFrames(path, [])
    if path.suffix.lower() == TEXT_CANDUMP_SUFFIX:
        _read_candump(path, log)
    else:
        _read_generic(path, log)
    return log
