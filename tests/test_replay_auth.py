"""Replay and SecOC: a log recorded with authentication replays bit-exactly and is verified
with the key; without the key the report says "not verified"; with a wrong key the replay is
untrustworthy (the MAC failures are counted defects)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from can_bridge.codec import SecOCKey
from can_bridge.codec.secoc import KEY_ENV
from canloop.bench import BenchOptions, run_bench
from canloop.cli import main
from canloop.report import write_run
from canloop.scenarios import load_scenario

GOLDEN = Path(__file__).parent / "data" / "golden" / "paper-lyapunov" / "bus.log"
KEY_HEX = "00112233445566778899aabbccddeeff"
STEPS = 30


@pytest.fixture(scope="module")
def secured_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("secured")
    key_file = folder / "key.hex"
    key_file.write_text(KEY_HEX + "\n")
    key = SecOCKey(bytes.fromhex(KEY_HEX))
    result = run_bench(load_scenario("paper"), "lyapunov",
                       BenchOptions(log_path=folder / "bus.log", key=key), steps=STEPS)
    assert result.auth == "on"
    write_run(folder, result.run, plots=False)  # run.json beside the log: the recorded law
    return folder / "bus.log", key_file


def _replay(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    try:
        code = main(["replay", *argv])
    except SystemExit as exit_:
        code = int(exit_.code or 0)
    out, err = capsys.readouterr()
    return code, out + err


def test_an_authenticated_log_is_verified_with_the_key(secured_run, capsys, monkeypatch,
                                                       tmp_path) -> None:  # fmt: skip
    monkeypatch.delenv(KEY_ENV, raising=False)
    log, key_file = secured_run
    report = tmp_path / "report.json"
    code, out = _replay(capsys, str(log), "--key-file", str(key_file), "--report", str(report))
    assert code == 0, out
    assert "authentication: verified with the key" in out and "none rejected" in out
    assert f"matching {STEPS}" in out and "result: PASS" in out
    assert json.loads(report.read_text())["authentication"].startswith("verified with the key")
    monkeypatch.setenv(KEY_ENV, KEY_HEX)  # the environment variable is a key source too
    code, out = _replay(capsys, str(log))
    assert code == 0 and "verified with the key" in out


def test_without_the_key_the_replay_says_not_verified(secured_run, capsys, monkeypatch) -> None:
    monkeypatch.delenv(KEY_ENV, raising=False)
    log, _ = secured_run
    code, out = _replay(capsys, str(log))
    assert code == 0, out
    assert f"not verified (no key; {STEPS + 1 + 2 * STEPS} authenticator PDUs in the log)" in out
    assert "result: PASS" in out


def test_a_wrong_key_makes_the_replay_untrustworthy(secured_run, capsys, monkeypatch,
                                                    tmp_path) -> None:  # fmt: skip
    monkeypatch.delenv(KEY_ENV, raising=False)
    log, _ = secured_run
    wrong = tmp_path / "wrong.hex"
    wrong.write_text("ff" * 16)
    code, out = _replay(capsys, str(log), "--law", "lyapunov", "--key-file", str(wrong))
    assert code == 2, out
    assert ("mac" in out and "UNTRUSTWORTHY" in out) or "canloop: error" in out


def test_golden_logs_have_no_authenticator_and_still_pass(capsys, monkeypatch) -> None:
    monkeypatch.delenv(KEY_ENV, raising=False)
    code, out = _replay(capsys, str(GOLDEN))
    assert code == 0, out
    assert "authentication: not verified (the log carries no authenticator PDUs)" in out


def test_auth_on_without_a_key_is_a_one_line_error(capsys, monkeypatch) -> None:
    monkeypatch.delenv(KEY_ENV, raising=False)
    code, out = _replay(capsys, str(GOLDEN), "--auth", "on")
    assert code == 2 and "canloop: error: --auth on: no SecOC key" in out
    assert "Traceback" not in out
