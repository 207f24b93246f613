"""Issue 13's twelve newcomer defects, one test (or more) each: consistent partial run folders
under any number of signals, no tracebacks, one-line errors, unique and clean run folders."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from can_bridge.codec import Codec, Decoded
from canloop.bench import BenchOptions, run_bench
from canloop.cli import main
from canloop.scenarios import load_scenario
from canloop.sim import fmu_plant_factory, run_closed_loop
from core.errors import CanloopError
from core.interrupts import deferred_interrupts
from core.runlog import check_rows, check_run_folder, read_signals

REPO = Path(__file__).resolve().parents[1]


def _cli(*argv: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "canloop", *argv], capture_output=True,
                          text=True, timeout=timeout, cwd=REPO)  # fmt: skip


def _error(capsys: pytest.CaptureFixture, argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("canloop: error: ") and err.count("\n") == 1, err
    return err


# --- 1: signals while the run folder is written -------------------------------------------


def test_signals_during_writing_cannot_cut_the_run_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import canloop.report as report

    result = run_closed_loop(load_scenario("paper"), "lyapunov", steps=60)
    original = report.write_signals

    def impatient(folder: Path, columns: dict) -> Path:  # the user presses Ctrl-C 3 times
        for _ in range(3):
            os.kill(os.getpid(), signal.SIGINT)
        return original(folder, columns)

    monkeypatch.setattr(report, "write_signals", impatient)
    with deferred_interrupts():
        os.kill(os.getpid(), signal.SIGINT)  # the first Ctrl-C: the loop would stop here
        report.write_run(tmp_path / "run", result, plots=False)
    info = check_run_folder(tmp_path / "run")
    check_rows(tmp_path / "run", info, len(read_signals(tmp_path / "run")["t"]))
    assert info["samples_recorded"] == 60 and (tmp_path / "run" / "metrics.json").is_file()


def test_any_number_of_ctrl_c_leaves_a_consistent_marked_partial_run(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "canloop", "run", "--scenario", "paper",
                             "--no-plots", "-o", str(out)], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    deadline = time.monotonic() + 120
    while not (out / "bus.log").is_file() and proc.poll() is None:  # the loop has started
        assert time.monotonic() < deadline
        time.sleep(0.005)
    while proc.poll() is None:  # Ctrl-C every 20 ms until it has gone
        proc.send_signal(signal.SIGINT)
        time.sleep(0.02)
    _, err = proc.communicate()
    assert "Traceback" not in err
    assert (out / "run.json").is_file(), (proc.returncode, err)
    info = check_run_folder(out)
    columns = read_signals(out)
    check_rows(out, info, len(columns["t"]))
    for name in ("metrics.json", "metrics.md", "bench.json", "bus.log", "report.html"):
        assert (out / name).is_file(), name
    if proc.returncode == 130:
        assert info["completed"] is False and info["samples_recorded"] < info["samples_planned"]
        assert "partial run" in err or "interrupted" in err
        frames = list(can.LogReader(out / "bus.log"))
        assert Codec().db.get_message_by_frame_id(frames[-1].arbitration_id).name == "BenchControl"
    else:
        assert proc.returncode == 0 and info["completed"] is True


def test_plot_refuses_a_truncated_or_unfinished_folder_and_flags_a_partial_one(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:  # fmt: skip
    out = tmp_path / "run"
    assert main(["sim", "--scenario", "paper", "--steps", "40", "--no-plots", "-o", str(out)]) == 0
    info = json.loads((out / "run.json").read_text())
    info["completed"] = False
    (out / "run.json").write_text(json.dumps(info))
    capsys.readouterr()
    assert main(["plot", str(out)]) == 0
    assert "partial run" in capsys.readouterr().err
    lines = (out / "signals.csv").read_text().splitlines(keepends=True)
    (out / "signals.csv").write_text("".join(lines[:20]))
    assert "truncated: 19 rows, run.json records 40" in _error(capsys, ["plot", str(out)])
    (out / "run.json").unlink()
    assert "incomplete run folder" in _error(capsys, ["plot", str(out)])


# --- 2: tracebacks ------------------------------------------------------------------------


def test_plot_into_an_existing_file(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "run"
    assert main(["sim", "--scenario", "paper", "--steps", "10", "--no-plots", "-o", str(out)]) == 0
    (tmp_path / "file").write_text("x")
    assert "not a folder" in _error(capsys, ["plot", str(out), "-o", str(tmp_path / "file")])


def test_a_tiny_ts_is_refused_before_allocating(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    path = tmp_path / "tiny.toml"
    path.write_text("ts = 1e-9\n[reference]\nwaypoints = [[0, 0], [50, 0], [50, 50]]\n")
    err = _error(capsys, ["sim", "--scenario", str(path), "--no-plots", "-o", str(tmp_path / "r")])
    assert "samples" in err and "2,000,000" in err and "larger ts" in err


def test_a_closed_pipe_ends_quietly() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "canloop", "fmu", "info"], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    assert proc.stdout is not None
    proc.stdout.close()  # `| head` that has already gone
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 141, err
    assert b"Traceback" not in err and b"Exception ignored" not in err


# --- 3 ------------------------------------------------------------------------------------


def test_compare_refuses_a_repeated_law(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    err = _error(capsys, ["compare", "--scenario", "paper", "--laws", "lyapunov,lyapunov",
                          "--steps", "5", "--no-plots", "-o", str(tmp_path / "c")])  # fmt: skip
    assert "more than once" in err and not (tmp_path / "c").exists()


# --- 4 ------------------------------------------------------------------------------------


def test_aborted_frame_carries_the_time_of_its_sample(tmp_path: Path) -> None:
    scenario = load_scenario("paper")
    fmu = fmu_plant_factory()

    def factory(params: dict) -> object:
        plant = fmu(params)
        steps = [0]
        original = plant.do_step

        def do_step(dt: float) -> None:
            steps[0] += 1
            if steps[0] == 12:
                os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C during sample 11
            original(dt)

        plant.do_step = do_step  # type: ignore[method-assign]
        return plant

    with deferred_interrupts():
        result = run_bench(scenario, "lyapunov", BenchOptions(log_path=tmp_path / "bus.log"),
                           plant_factory=factory)  # type: ignore[arg-type]
    assert not result.run.completed and result.gateway.samples == 12
    codec = Codec()
    last = list(can.LogReader(tmp_path / "bus.log"))[-1]
    decoded = codec.decode_stateless(last)
    assert isinstance(decoded, Decoded) and decoded.message_name == "BenchControl"
    assert decoded.signals["SampleIndex"] == 12
    assert last.timestamp == pytest.approx(12 * scenario.ts)


# --- 5, 7, 8, 9, 10: refused inputs and the messages that say why -------------------------


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["sim", "--scenario", "paper", "--seed", "99999999999"], "seed: must be <= 2147483647"),
        (["sim", "--scenario", "paper", "--seed", "-1"], "seed: must be >= 0"),
        (["sim", "--scenario", "paper", "--set", "seed=4294967296"], "must be <= 2147483647"),
        (["run", "--scenario", "paper", "--log", "x.txt"], "not a format `canloop replay` reads"),
        (["sim", "--scenario", "paper", "--set", "x0=5"], "x0: set by [initial_offset]"),
        (["run", "--scenario", "paper", "--speedup", "10"], "--speedup paces real time"),
        (["run", "--scenario", "paper", "--rate", "100"], "--rate is gone"),
        (["run", "--scenario", "paper", "--bitrate", "250000"], "the virtual bus has no bit"),
        (["replay", "tests/data/golden/paper-lyapunov/bus.log", "--allow", "bogus"],
         "--allow bogus: not a defect reason"),
        (["sim", "--scenario", "/etc"], "is a directory, not a scenario file"),
        (["sim", "--scenario", "paper", "--gain", "k1=nan"], "gain k1: value 'nan'"),
        (["sim", "--scenario", "paper", "--set", "wheelbase=-1"], "wheelbase: must be > 0 m"),
        (["sim", "--scenario", "paper", "--set", "wheelbase=0"], "wheelbase: must be > 0 m"),
    ],
)
def test_bad_inputs_are_refused_with_one_line(argv: list[str], needle: str, tmp_path: Path,
                                              capsys: pytest.CaptureFixture,
                                              monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    monkeypatch.chdir(REPO)
    err = _error(capsys, [*argv, "--no-plots", "-o", str(tmp_path / "r")]
                 if argv[0] != "replay" else argv)
    assert needle in err


def test_a_seed_in_range_is_recorded_as_used(tmp_path: Path) -> None:
    out = tmp_path / "r"
    assert main(["sim", "--scenario", "paper", "--steps", "3", "--no-plots", "--seed",
                 "2147483647", "-o", str(out)]) == 0  # fmt: skip
    assert json.loads((out / "run.json").read_text())["plant_parameters"]["seed"] == 2147483647


def test_a_bad_gain_in_a_scenario_names_file_and_key(tmp_path: Path) -> None:
    path = tmp_path / "g.toml"
    path.write_text("[reference]\nwaypoints = [[0, 0], [50, 0]]\n[gains.lyapunov]\nk1 = -1\n")
    with pytest.raises(CanloopError, match=r"g\.toml: gains\.lyapunov\.k1: gain k1 must be > 0"):
        load_scenario(path)


def test_replay_messages_say_what_is_wrong(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    (tmp_path / "bus.log").write_text("")
    err = _error(capsys, ["replay", str(tmp_path / "bus.log"), "--law", "lyapunov", "--ts", "0.1"])
    assert "no frames" in err and "another DBC" not in err
    (tmp_path / "run.json").write_text("{}")
    err = _error(capsys, ["replay", str(tmp_path / "bus.log")])
    assert "run.json: records no law" in err and "beside" not in err


def test_a_bad_signals_csv_names_line_and_column(tmp_path: Path) -> None:
    header = "t,x_true,y_true,x_ref,y_ref\n"
    (tmp_path / "signals.csv").write_text(header + "0,1,2,3,4\n0.1,1,2,3\n")
    with pytest.raises(CanloopError, match="line 3 has 4 values, the header 5") as info:
        read_signals(tmp_path)
    assert "usecols" not in str(info.value)
    (tmp_path / "signals.csv").write_text(header + "0,1,2,3,oops\n")
    with pytest.raises(CanloopError, match="line 2, column y_ref: 'oops' is not a number"):
        read_signals(tmp_path)


# --- 6: reused run folders ----------------------------------------------------------------


def test_reusing_a_run_folder_removes_the_earlier_runs_files(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["run", "--scenario", "paper", "--steps", "20", "-o", str(out)]) == 0
    (out / "plots" / "old.png").write_bytes(b"png")
    assert main(["sim", "--scenario", "paper", "--steps", "10", "--no-plots", "-o", str(out)]) == 0
    assert not (out / "bus.log").exists() and not (out / "bench.json").exists()
    assert not list((out / "plots").glob("*.png"))
    assert json.loads((out / "run.json").read_text())["samples_recorded"] == 10


def test_a_folder_that_is_no_run_folder_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    err = _error(capsys, ["sim", "--scenario", "paper", "--steps", "3", "-o", str(tmp_path)])
    assert "not a run folder" in err and (tmp_path / "notes.txt").read_text() == "mine"


# --- 11 -----------------------------------------------------------------------------------


def test_default_run_folders_are_unique_within_one_second(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from canloop.report import default_run_dir

    monkeypatch.setattr(time, "strftime", lambda fmt: "20261215-201500")
    first = default_run_dir("paper", "smc", root=tmp_path)
    second = default_run_dir("paper", "smc", root=tmp_path)
    assert first != second and first.is_dir() and second.is_dir()


# --- 12 -----------------------------------------------------------------------------------


def test_plot_redraws_a_compare_folder(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "cmp"
    assert main(["compare", "--scenario", "paper", "--steps", "30", "--no-plots",
                 "-o", str(out)]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["plot", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["runs"] == ["lyapunov", "smc"]
    assert (out / "plots" / "results.png").stat().st_size > 10_000
