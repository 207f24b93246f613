"""The shared-data rule itself: skip when absent, fail when CI requires the data."""

from __future__ import annotations

from pathlib import Path

import data_support
import pytest

from core.scenario import find_data_file, shared_data_dirs


@pytest.mark.parametrize(("required", "outcome"), [("1", pytest.fail.Exception),
                                                   ("", pytest.skip.Exception)])  # fmt: skip
def test_missing_data_skips_unless_required(monkeypatch: pytest.MonkeyPatch, required: str,
                                            outcome: type[BaseException]) -> None:  # fmt: skip
    monkeypatch.setattr(data_support, "find_data_file", lambda name: None)
    monkeypatch.setenv(data_support.REQUIRE_DATA_VARIABLE, required)
    with pytest.raises(outcome, match="absent"):
        data_support.require_shared_file("anything.txt")


def test_the_lookup_is_the_env_variable_then_beside_the_checkout(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv("CANLOOP_DATA_DIR", str(tmp_path))
    (tmp_path / "probe.txt").write_text("x")
    dirs = shared_data_dirs()
    assert dirs[0] == tmp_path
    assert dirs[1] == Path(__file__).resolve().parents[1].parent / "shared" / "data"
    assert find_data_file("probe.txt") == tmp_path / "probe.txt"
    assert find_data_file("no-such-file.txt") is None
