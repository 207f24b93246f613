"""The fast candump reader (``can_bridge.candump``) equals python-can's ``CanutilsLogReader``:
on every golden log, on fuzzed lines (frames slot by slot, errors by type and message) and on
whole files with corrupt lines (``logs.read_log``)."""

from __future__ import annotations

import io
from pathlib import Path

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from can_bridge.candump import read_text
from can_bridge.codec.frame import KNOWN_SLOTS
from can_bridge.logs import ReadDefect, read_log

GOLDEN = sorted((Path(__file__).parent / "data" / "golden").glob("*/bus.log"))
SLOTS = sorted(KNOWN_SLOTS - {"__weakref__"})


def python_can(line: str) -> can.Message | tuple[type, str] | None:
    """What python-can's reader makes of one line: its frame, None (blank) or its error."""
    try:
        frames = list(can.io.CanutilsLogReader(io.StringIO(line)))
    except (ValueError, IndexError) as error:
        return type(error), str(error)
    return frames[0] if frames else None


def fast(line: str) -> can.Message | tuple[type, str] | None:
    frames, errors = read_text(line + "\n")
    if errors:
        ((number, text, error),) = errors
        assert (number, text) == (1, line)
        return type(error), str(error)
    assert len(frames) <= 1
    return frames[0] if frames else None


def _equal(a: object, b: object) -> bool:
    return type(a) is type(b) and (a == b or (a != a and b != b))  # NaN timestamps too


def same(a: object, b: object) -> bool:
    if not isinstance(a, can.Message) or not isinstance(b, can.Message):
        return a == b
    return all(_equal(getattr(a, s), getattr(b, s)) for s in SLOTS)


def test_golden_logs_exist() -> None:
    assert len(GOLDEN) >= 4


@pytest.mark.parametrize("path", GOLDEN, ids=lambda p: p.parent.name)
def test_every_golden_log_reads_as_python_can_reads_it(path: Path) -> None:
    with can.io.CanutilsLogReader(path) as reader:
        expected = list(reader)
    got, errors = read_text(path.read_text(encoding="ascii"))
    assert errors == []
    assert len(got) == len(expected) > 0
    assert all(same(a, b) for a, b in zip(got, expected, strict=True))


HEX = "0123456789abcdefABCDEF"
_timestamp = st.one_of(
    st.floats(0, 1e9, allow_nan=False).map(lambda t: f"{t:.6f}"),
    st.sampled_from(["0.0", "12", "-1.5", "1e3", "1.5e-3", "inf", "nan", "", "1.", ".5",
                     "0x10", "1_0.5", "(1.0)", "1.0.0", "٣.٥"]),
)  # fmt: skip
_channel = st.one_of(st.sampled_from(["vcan0", "can1", "0", "12", "a#b", "x(y", "ch)"]),
                     st.text(alphabet="abc01#()_-", min_size=1, max_size=6))  # fmt: skip
_frame_id = st.text(alphabet=HEX + "xg", min_size=0, max_size=9)
_data = st.one_of(st.text(alphabet=HEX, min_size=0, max_size=20),
                  st.sampled_from(["R", "R8", "r3", "#1AABB", "#0", "#", "##", "Rx", "1G"]))
_direction = st.sampled_from(["", " R", " T", " r", " t", " X", "  R", "\tT"])
_space = st.sampled_from([" ", " ", " ", "  ", "\t"])


@st.composite
def candump_lines(draw: st.DrawFn) -> str:
    """Lines near the bench's own (most of them well-formed) and broken ones of every kind."""
    if draw(st.integers(0, 9)) == 0:
        return draw(st.text(alphabet=" ()#.0123456789abcdefRTvcan\t\r", max_size=40))
    line = (f"({draw(_timestamp)}){draw(_space)}{draw(_channel)}{draw(_space)}"
            f"{draw(_frame_id)}#{draw(_data)}{draw(_direction)}")  # fmt: skip
    pad = draw(st.sampled_from(["", "", "", " ", "\r", "\t "]))
    return draw(st.sampled_from([line, line + pad, pad + line]))


@settings(max_examples=3000)
@given(candump_lines())
def test_fuzzed_lines_read_as_python_can_reads_them(line: str) -> None:
    assert same(fast(line), python_can(line)), line


@settings(max_examples=300)
@given(st.lists(candump_lines(), max_size=12), st.booleans())
def test_a_whole_file_keeps_every_readable_frame_and_counts_every_bad_line(
    tmp_path_factory: pytest.TempPathFactory, lines: list[str], final_newline: bool
) -> None:
    text = "\n".join(lines) + ("\n" if final_newline and lines else "")
    path = tmp_path_factory.mktemp("log") / "bus.log"
    path.write_text(text, encoding="utf-8")
    try:
        text.encode("ascii")
    except UnicodeEncodeError:
        assert read_log(path).defects[ReadDefect.READ_ERROR] == 1
        return
    log = read_log(path)
    read_back = path.read_text(encoding="ascii").split("\n")  # newlines as python-can opens it
    if read_back[-1] == "":
        read_back.pop()
    expected = [python_can(line) for line in read_back]
    frames = [r for r in expected if isinstance(r, can.Message)]
    assert len(log.frames) == len(frames)
    assert all(same(a, b) for a, b in zip(log.frames, frames, strict=True))
    bad = [number for number, r in enumerate(expected, start=1) if isinstance(r, tuple)]
    assert log.defects[ReadDefect.CORRUPT_LINE] == len(bad)
    _, errors = read_text(path.read_text(encoding="ascii"))
    assert [number for number, _, _ in errors] == bad  # each named by its own line number
