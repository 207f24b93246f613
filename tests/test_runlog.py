"""Run-folder signal files: bit-exact round trip and clear errors on bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from canloop.errors import CanloopError
from canloop.runlog import COLUMNS, read_signals, write_signals


def test_signals_round_trip_bit_exact(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    columns = {name: rng.normal(size=57) * 10.0 ** rng.integers(-9, 9) for name in COLUMNS}
    write_signals(tmp_path, columns)
    back = read_signals(tmp_path)
    assert list(back) == list(COLUMNS)
    for name in COLUMNS:
        np.testing.assert_array_equal(back[name], columns[name])


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("", "empty"),
        ("a,b\n1,2\n", "not a canloop signals file"),
        ("t,x_true,y_true,x_ref,y_ref\n1,2,3,4,oops\n", "corrupt"),
    ],
)
def test_bad_signal_files_raise_one_line_errors(tmp_path: Path, content: str, message: str) -> None:
    (tmp_path / "signals.csv").write_text(content)
    with pytest.raises(CanloopError, match=message):
        read_signals(tmp_path)


def test_missing_run_folder(tmp_path: Path) -> None:
    with pytest.raises(CanloopError, match="no such run"):
        read_signals(tmp_path / "nope")


def test_every_column_is_documented() -> None:
    doc = (Path(__file__).parents[1] / "docs" / "run_format.md").read_text()
    for name, (unit, _) in COLUMNS.items():
        assert f"| `{name}` | {unit or '–'} |" in doc, name
