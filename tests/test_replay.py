"""CAN log replay (can_bridge.logs, canloop.replay.compare, `canloop replay`).

Golden logs (tests/data/golden/, re-recorded by scripts/record-golden) must replay bit-exact
against the current controllers; a one-line controller change must fail with a first-divergence
report; every kind of bad log must end in a counted reason and a non-zero exit, never a
traceback. The timed replay onto a bus runs here on python-can's virtual bus (in-process
controller thread) and in tests/test_replay_uml.py on a real vcan0.
"""

from __future__ import annotations

import json
import math
import shutil
import threading
import time
from collections.abc import Callable
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

from can_bridge.bus import open_bus, private_virtual_channel
from can_bridge.codec import Codec, ControlMode
from can_bridge.controller_node import ControllerNode
from can_bridge.logs import read_log
from can_bridge.sample_table import plant_side, replayed_table, sample_table
from canloop.bench import serve
from canloop.cli import main
from canloop.replay.compare import Outcome, compare_tables, default_tolerances
from canloop.replay.driver import replay_offline, replay_onto
from canloop.replay.report import ReplayResult
from canloop.sim import wheelbase_of
from controllers import lyapunov
from controllers.registry import make_controller
from core.metrics import chattering_index
from core.types import ReferenceSample, VehiclePose
from dbc import DBC_PATH

GOLDEN = Path(__file__).resolve().parent / "data" / "golden"
GOLDEN_LOGS = sorted(GOLDEN.glob("*/bus.log"))
PAPER_LYAPUNOV = GOLDEN / "paper-lyapunov" / "bus.log"
FRAMES_PER_SAMPLE = 10  # bench + 3 pose + 3 reference + command + 2 diagnostics
SESSION_ID = Codec().message("ControllerSession").frame_id
GOLDEN_MAX_BYTES = 32_000  # "keep them small": 40 samples of candump text are ~16 kB


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(["replay", *argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, out, err


def copy_golden(tmp_path: Path, name: str = "paper-lyapunov") -> Path:
    """A writable copy of one golden folder; returns its bus.log."""
    folder = tmp_path / name
    shutil.copytree(GOLDEN / name, folder)
    return folder / "bus.log"


def lines_of(log: Path) -> list[str]:
    return log.read_text().splitlines(keepends=True)


def frame_id_of(line: str) -> int:
    return int(line.split()[2].split("#")[0], 16)


def offline_result(log_path: Path, **gains: float) -> ReplayResult:
    run = json.loads((log_path.parent / "run.json").read_text())
    log = read_log(log_path)
    recorded = sample_table(log.frames)
    controller = make_controller(run["law"], wheelbase_of(run["plant_parameters"]),
                                 {**run["gains"], **gains}, run["controller_options"])
    replayed = replayed_table(replay_offline(log.frames, controller, run["ts"]).frames)
    comparison = compare_tables(recorded, replayed)
    return ReplayResult(log, recorded, replayed, comparison, {"law": run["law"],
                        "source": "test"}, run["ts"])  # fmt: skip


# --- golden logs ---------------------------------------------------------------------------------


def test_golden_set_covers_both_laws_and_two_scenarios_and_stays_small() -> None:
    runs = [json.loads((log.parent / "run.json").read_text()) for log in GOLDEN_LOGS]
    assert {run["law"] for run in runs} == {"lyapunov", "smc"}
    assert len({run["scenario"] for run in runs}) >= 2
    assert {(run["scenario"], run["law"]) for run in runs} == {
        (s, law) for s in {run["scenario"] for run in runs} for law in ("lyapunov", "smc")
    }
    for log in GOLDEN_LOGS:
        assert log.stat().st_size < GOLDEN_MAX_BYTES
        samples = len(sample_table(read_log(log).frames).samples)
        assert 30 <= samples <= 50, (log, samples)


@pytest.mark.parametrize("log", GOLDEN_LOGS, ids=lambda p: p.parent.name)
def test_golden_log_replays_bit_exact(log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(capsys, str(log))
    assert code == 0, out
    result = offline_result(log)
    samples = len(result.recorded.samples)
    # exact: same inputs, same law, same codec -> identical frames, CRC included
    assert result.comparison.counts[Outcome.MATCH] == samples
    assert result.defects() == {}
    # logs recorded before the ControllerSession announcement (can_bridge/session.py) have none
    sessions = sum(m.arbitration_id == SESSION_ID for m in read_log(log).frames)
    assert sessions in (0, samples)
    assert result.recorded.frames == FRAMES_PER_SAMPLE * samples + sessions + 1  # + FINISHED
    assert f"compared {samples}, matching {samples}, mismatching 0" in out
    assert out.rstrip().endswith("result: PASS")


def test_replay_is_independent_of_the_engine(capsys: pytest.CaptureFixture[str]) -> None:
    """A second, minimal replay straight from cantools agrees with every recorded command."""
    db = cantools.database.load_file(DBC_PATH)
    codec = Codec()
    controller = make_controller("lyapunov", 1.794)
    signals: dict[str, dict[str, float]] = {}
    agreed = 0
    for msg in can.LogReader(str(PAPER_LYAPUNOV)):
        message = db.get_message_by_frame_id(msg.arbitration_id)
        signals[message.name] = message.decode(bytes(msg.data), decode_choices=False)
        if message.name == "ReferenceDerivatives":  # the last input frame of a sample
            p, m, st = (signals[n] for n in ("VehiclePose", "VehicleMotion", "VehicleSteering"))
            rp, rm, rd = (signals[n] for n in ("ReferencePosition", "ReferenceMotion",
                                               "ReferenceDerivatives"))  # fmt: skip
            pose = VehiclePose(p["VehicleX"], p["VehicleY"], m["VehicleYaw"], m["VehicleSpeed"],
                               m["VehicleYawRate"], st["VehicleSteeringAngle"])  # fmt: skip
            ref = ReferenceSample(rp["RefX"], rp["RefY"], rm["RefYaw"], rm["RefSpeed"],
                                  rm["RefYawRate"], rd["RefAccel"], rd["RefYawAccel"],
                                  rd["RefTime"])  # fmt: skip
            expected = codec.encode_command(controller.step(pose, ref, 0.1), ControlMode.TRACKING,
                                            int(signals["VehiclePose"]["VehiclePose_Counter"]),
                                            saturate=True)  # fmt: skip
        if message.name == "ControlCommand":
            assert bytes(msg.data) == bytes(expected.data)
            agreed += 1
    assert agreed == 40


# --- a deliberate change must fail, with a useful report -----------------------------------------


def test_gain_override_fails_with_first_divergence(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(capsys, str(PAPER_LYAPUNOV), "--gain", "k2=1.2")
    assert code == 1
    result = offline_result(PAPER_LYAPUNOV, k2=1.2)
    first = result.comparison.first_divergence
    assert first is not None
    before = [s for s in result.comparison.samples if s.index < first.index]
    assert all(s.outcome is Outcome.MATCH for s in before)
    recorded = result.recorded.by_index()[first.index].command_value
    replayed = result.replayed.by_index()[first.index].command_value
    assert recorded is not None and replayed is not None
    # k2 only enters the steering (eq. 8, omega); the speed command is unchanged
    assert recorded.command.speed == replayed.command.speed
    assert recorded.command.steering_angle != replayed.command.steering_angle
    line = next(line for line in out.splitlines() if line.startswith("first divergence:"))
    assert f"sample {first.index} (t = {first.time:.3f} s, counter {first.counter})" in line
    deg = math.degrees  # angles are shown in degrees (the DBC and the log stay in rad)
    assert (f"ControlCommand.SteeringAngleCmd recorded {deg(recorded.command.steering_angle):.6g} "
            f"deg, replayed {deg(replayed.command.steering_angle):.6g} deg") in line  # fmt: skip
    assert "result: FAIL" in out


def test_one_line_change_of_a_default_gain_fails(monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """As if `K3 = 3.0` in controllers/lyapunov.py were edited to 3.3 (the log has gains {})."""
    defaults = lyapunov.LyapunovGains.__init__.__defaults__
    assert defaults == (lyapunov.K1, lyapunov.K2, lyapunov.K3)
    monkeypatch.setattr(lyapunov.LyapunovGains.__init__, "__defaults__",
                        (lyapunov.K1, lyapunov.K2, 3.3))  # fmt: skip
    code, out, _ = run_cli(capsys, str(PAPER_LYAPUNOV))
    assert code == 1
    assert "first divergence: sample " in out and "SteeringAngleCmd recorded" in out


# --- tolerance mode ------------------------------------------------------------------------------


def shifted_command_log(tmp_path: Path, sample: int, steering_shift: float) -> Path:
    """The golden log with sample ``sample``'s steering command moved by ``steering_shift``."""
    log = copy_golden(tmp_path)
    codec = Codec()
    command_id = codec.message("ControlCommand").frame_id
    frames = read_log(log).frames
    commands = [i for i, m in enumerate(frames) if m.arbitration_id == command_id]
    i = commands[sample]
    value = codec.decode_stateless(frames[i]).signals
    signals = {**value, "SteeringAngleCmd": value["SteeringAngleCmd"] + steering_shift}
    replaced = codec.encode_signals("ControlCommand", signals, sample % 16,
                                    timestamp=frames[i].timestamp)  # fmt: skip
    frames[i] = replaced
    with can.Logger(str(log)) as writer:
        for msg in frames:
            writer.on_message_received(msg)
    return log


def test_tolerance_accepts_one_resolution_step_bit_exact_does_not(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    resolution = default_tolerances(Codec())["SteeringAngleCmd"]
    assert resolution == pytest.approx(1e-4)  # the DBC scale of SteeringAngleCmd
    log = shifted_command_log(tmp_path, sample=5, steering_shift=resolution)
    code, out, _ = run_cli(capsys, str(log))
    assert code == 1
    assert "first divergence: sample 5 (t = 0.500 s, counter 5): ControlCommand.Steering" in out
    code, out, _ = run_cli(capsys, str(log), "--tolerance")
    assert code == 0, out
    code, out, _ = run_cli(capsys, str(log), "--tolerance", "SteeringAngleCmd=0")
    assert code == 1 and "sample 5" in out
    code, out, _ = run_cli(capsys, str(log), "--tolerance", "SteeringAngleCmd=5e-5")
    assert code == 1  # half a step is less than the one-step shift


def test_two_steps_off_fail_the_default_tolerance(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    log = shifted_command_log(tmp_path, sample=7, steering_shift=2e-4)
    code, out, _ = run_cli(capsys, str(log), "--tolerance")
    assert code == 1
    assert "sample 7" in out and f"delta {math.degrees(-2e-4):+.6g} deg" in out
    code, _, _ = run_cli(capsys, str(log), "--tolerance", "SteeringAngleCmd=2e-4")
    assert code == 0


def test_unknown_tolerance_signal_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, str(PAPER_LYAPUNOV), "--tolerance", "Steering=1")
    assert code == 2
    assert err.count("\n") == 1 and "SteeringAngleCmd" in err  # lists the valid names


# --- formats, what-if, reports -------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".csv"])
def test_other_python_can_formats_replay(tmp_path: Path, suffix: str,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    source = copy_golden(tmp_path, "lane_change-smc")
    target = source.with_suffix(suffix)
    with can.Logger(str(target)) as writer:
        for msg in can.LogReader(str(source)):
            writer.on_message_received(msg)
    code, out, _ = run_cli(capsys, str(target))
    assert code == 0, out
    assert "compared 40, matching 40" in out


def test_what_if_law_prints_metric_deltas(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(capsys, str(PAPER_LYAPUNOV), "--law", "smc")
    assert code == 1  # another law answers differently: the comparison says so
    assert "law smc (what-if)" in out
    row = next(line for line in out.splitlines() if line.startswith("rms_steering_rate"))
    recorded_rate, replayed_rate, delta = (float(v) for v in row.split()[-3:])
    assert delta == pytest.approx(replayed_rate - recorded_rate, rel=1e-5)  # 6 printed digits
    # the recorded column, independently from the log's ControlCommand frames
    db = cantools.database.load_file(DBC_PATH)
    steering = np.array([
        db.decode_message(msg.arbitration_id, bytes(msg.data))["SteeringAngleCmd"]
        for msg in can.LogReader(str(PAPER_LYAPUNOV)) if msg.arbitration_id == 0x100
    ])  # fmt: skip
    rate = np.diff(steering) / 0.1
    assert "rms_steering_rate [deg/s]" in row  # shown in degrees
    assert recorded_rate == pytest.approx(math.degrees(math.sqrt(np.mean(rate**2))), rel=1e-5)
    chatter = next(line for line in out.splitlines() if line.startswith("chattering_index"))
    assert float(chatter.split()[1]) == pytest.approx(chattering_index(steering, 0.1), rel=1e-5)


def test_report_files_hold_the_full_diff(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    report = tmp_path / "out" / "diff.json"
    code, _, _ = run_cli(capsys, str(PAPER_LYAPUNOV), "--gain", "k1=0.5", "--report",
                         str(report))  # fmt: skip
    assert code == 1
    data = json.loads(report.read_text())
    result = offline_result(PAPER_LYAPUNOV, k1=0.5)
    mismatching = result.comparison.counts[Outcome.MISMATCH]
    assert data["counts"]["mismatch"] == mismatching > 0
    assert len(data["samples"]) == mismatching  # every non-matching sample, none left out
    first = data["samples"][0]
    assert first["index"] == result.comparison.first_divergence.index
    assert any(d["signal"] == "SpeedCmd" for s in data["samples"] for d in s["diffs"])  # k1: v
    png = report.with_suffix(".png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    markdown = tmp_path / "diff.md"
    code, _, _ = run_cli(capsys, str(PAPER_LYAPUNOV), "--gain", "k1=0.5", "--report",
                         str(markdown))  # fmt: skip
    text = markdown.read_text()
    assert "| metric | unit | recorded | replayed | delta |" in text
    assert text.count("| mismatch |") >= mismatching
    assert "![recorded vs replayed commands](diff.png)" in text


# --- bad logs ------------------------------------------------------------------------------------


def _cut_mid_line(lines: list[str]) -> str:
    return "".join(lines[:153]) + lines[153][:14]


def _corrupt_line(lines: list[str]) -> str:
    lines[42] = "(0.400000) vcan0 11G#XYZ R\n"
    return "".join(lines)


def _unknown_id(lines: list[str]) -> str:
    lines.insert(25, "(0.200000) vcan0 555#0102030405060708 R\n")
    return "".join(lines)


def _flip_pose_byte(lines: list[str]) -> str:
    i = next(i for i, line in enumerate(lines) if frame_id_of(line) == 0x110 and "(1.0" in line)
    head, data = lines[i].rsplit("#", 1)
    lines[i] = f"{head}#{data[:4]}{int(data[4:6], 16) ^ 0x01:02X}{data[6:]}"
    return "".join(lines)


def _drop_motion_frame(lines: list[str]) -> str:
    i = next(i for i, line in enumerate(lines) if frame_id_of(line) == 0x111 and "(1.5" in line)
    del lines[i]
    return "".join(lines)


def _duplicate_reference(lines: list[str]) -> str:
    i = next(i for i, line in enumerate(lines) if frame_id_of(line) == 0x120 and "(2.0" in line)
    lines.insert(i, lines[i])
    return "".join(lines)


def _drop_command(lines: list[str]) -> str:
    i = next(i for i, line in enumerate(lines) if frame_id_of(line) == 0x100 and "(2.5" in line)
    del lines[i]
    return "".join(lines)


def _other_dbc(lines: list[str]) -> str:
    return "".join(f"({k * 0.01:.6f}) vcan0 {0x7E0 + k % 3:03X}#0011223344556677 R\n"
                   for k in range(60))  # fmt: skip


def _empty(lines: list[str]) -> str:
    return ""


BAD_LOGS: list[tuple[str, Callable[[list[str]], str], int, tuple[str, ...]]] = [
    ("truncated", _cut_mid_line, 2, ("truncated 1", "no_finished 1")),
    ("corrupt_line", _corrupt_line, 2, ("corrupt_line 1",)),
    ("e2e_crc", _flip_pose_byte, 2, ("crc 1", "not_replayed 2")),
    ("missing_frame", _drop_motion_frame, 2, ("incomplete_inputs", "not_replayed")),
    ("duplicate_frame", _duplicate_reference, 2, ("counter 1",)),
    ("no_command", _drop_command, 2, ("no_recorded_command",)),
    ("other_dbc", _other_dbc, 2, ("unknown_id 60", "no_canloop_frames 1")),
    ("empty", _empty, 2, ("no_comparable_samples 1",)),
]


@pytest.mark.parametrize(("mutate", "code", "reasons"), [b[1:] for b in BAD_LOGS],
                         ids=[b[0] for b in BAD_LOGS])  # fmt: skip
def test_bad_log_is_counted_and_fails(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                      mutate: Callable[[list[str]], str], code: int,
                                      reasons: tuple[str, ...]) -> None:  # fmt: skip
    log = copy_golden(tmp_path)
    log.write_text(mutate(lines_of(log)))
    result_code, out, err = run_cli(capsys, str(log))
    assert result_code == code
    defects = next(line for line in out.splitlines() if line.startswith("defects:"))
    for reason in reasons:
        assert reason in defects, defects
    assert err.count("\n") == 1 and err.startswith("canloop: error: ")
    assert "UNTRUSTWORTHY" in out


def test_missing_frame_costs_exactly_the_samples_it_touches(tmp_path: Path) -> None:
    log = copy_golden(tmp_path)
    log.write_text(_drop_motion_frame(lines_of(log)))
    result = offline_result(log)
    # sample 15 loses its VehicleMotion; sample 16's VehicleMotion then jumps its counter by 2
    # and is rejected (max_delta_counter 1), so exactly these two samples get no input
    assert result.recorded.defects["counter"] == 1
    assert result.recorded.defects["incomplete_inputs"] == 2
    assert result.comparison.counts[Outcome.NOT_REPLAYED] == 2
    assert result.comparison.counts[Outcome.MATCH] == 38  # the other samples still compare


def test_unknown_id_alone_is_reported_but_allowed(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    log = copy_golden(tmp_path)
    log.write_text(_unknown_id(lines_of(log)))
    code, out, _ = run_cli(capsys, str(log))
    assert code == 0  # foreign traffic cannot change what the controller answers
    assert "defects: unknown_id 1" in out and "0x555" in out


def test_allow_accepts_a_named_defect(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = copy_golden(tmp_path)
    log.write_text(_duplicate_reference(lines_of(log)))
    code, out, _ = run_cli(capsys, str(log), "--allow", "counter")
    assert code == 0  # the repeated frame is rejected by E2E, the samples all still match
    assert "counter 1" in out and "compared 40, matching 40" in out


def test_corrupt_line_is_skipped_and_the_rest_is_compared(tmp_path: Path) -> None:
    log = copy_golden(tmp_path)
    log.write_text(_corrupt_line(lines_of(log)))
    frames = read_log(log)
    assert frames.defects == {"corrupt_line": 1}
    assert "line 43" in frames.examples["corrupt_line"][0]
    assert len(frames.frames) == 400  # 401 frames, one line lost


def test_truncated_blf_is_detected(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    source = copy_golden(tmp_path)
    blf = source.with_suffix(".blf")
    with can.Logger(str(blf)) as writer:
        for msg in can.LogReader(str(source)):
            writer.on_message_received(msg)
    data = blf.read_bytes()
    blf.write_bytes(data[: len(data) // 2])
    code, out, _ = run_cli(capsys, str(blf))
    assert code == 2
    assert "truncated 1" in out and "no_finished 1" in out


@pytest.mark.parametrize(("name", "content"), [("garbage.blf", b"\x00\x01not a blf" * 20),
                                               ("binary.log", b"\xff\xfe\x00garbage")])
def test_unreadable_log_fails_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          name: str, content: bytes) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    shutil.copy(GOLDEN / "paper-lyapunov" / "run.json", tmp_path / "run.json")
    code, out, err = run_cli(capsys, str(path))
    assert code == 2
    assert "read_error 1" in out
    assert err.count("\n") == 1


@pytest.mark.parametrize(("argv", "message"), [
    (["/nonexistent/bus.log"], "no such log file"),
    ([str(PAPER_LYAPUNOV), "--onto", "virtual:x"], "in-process only"),
    ([str(PAPER_LYAPUNOV), "--onto", "vcan0"], "IFACE:CHANNEL"),
    ([str(PAPER_LYAPUNOV), "--report", "x.txt"], ".md, .json or .html"),
    ([str(PAPER_LYAPUNOV), "--gain", "k9=1"], "unknown gain 'k9'"),
    ([str(PAPER_LYAPUNOV), "--ts", "0"], "--ts must be"),
])  # fmt: skip
def test_usage_errors_are_one_line(capsys: pytest.CaptureFixture[str], argv: list[str],
                                   message: str) -> None:
    code, _, err = run_cli(capsys, *argv)
    assert code == 2
    assert err.count("\n") == 1 and message in err


@pytest.mark.parametrize(("run_json", "message"), [
    ('{"law": "lyapunov", "gains": {"k1": "x"}, "ts": 0.1}', "gain k1 must be a number"),
    ('{"law": "lyapunov", "gains": [1], "ts": 0.1}', "gains must be an object"),
    ("[", "not a readable run.json"),
])  # fmt: skip
def test_bad_run_json_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                  run_json: str, message: str) -> None:
    log = copy_golden(tmp_path)
    (log.parent / "run.json").write_text(run_json)
    code, _, err = run_cli(capsys, str(log))
    assert code == 2
    assert err.count("\n") == 1 and message in err


def test_without_run_json_law_is_required(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "bus.log"
    shutil.copy(PAPER_LYAPUNOV, log)
    code, _, err = run_cli(capsys, str(log))
    assert code == 2 and "give --law" in err
    code, out, _ = run_cli(capsys, str(log), "--law", "lyapunov")  # Ts from BenchControl
    assert code == 0, out


def test_log_without_bench_control_numbers_samples_in_order() -> None:
    frames = [m for m in read_log(PAPER_LYAPUNOV).frames if m.arbitration_id != 0x080]
    table = sample_table(frames)
    assert [s.index for s in table.samples] == list(range(40))
    assert all(s.inputs and s.command is not None for s in table.samples)
    assert not table.has_bench_control and table.defects == {}
    replayed = replayed_table(replay_offline(frames, make_controller("lyapunov"), 0.1).frames)
    assert compare_tables(table, replayed).counts[Outcome.MATCH] == 40


def test_plant_side_drops_exactly_the_controller_answers() -> None:
    frames = read_log(PAPER_LYAPUNOV).frames
    kept = plant_side(frames)
    assert len(kept) == len(frames) - 3 * 40  # command + 2 diagnostics per sample
    assert {m.arbitration_id for m in kept}.isdisjoint({0x100, 0x300, 0x301})


# --- timed replay onto a bus ---------------------------------------------------------------------


def test_timed_replay_onto_a_bus_reaches_a_live_controller() -> None:
    """The plant side played onto a (virtual) bus; a controller thread answers over the bus."""
    channel = private_virtual_channel("replay-test")
    controller_bus = open_bus("virtual", channel)
    player, capture = open_bus("virtual", channel), open_bus("virtual", channel)
    # generous watchdog: a stalled test machine must not turn into safe-stop commands
    log = GOLDEN / "lane_change-smc" / "bus.log"
    run = json.loads((log.parent / "run.json").read_text())
    controller = make_controller(run["law"], wheelbase_of(run["plant_parameters"]), run["gains"],
                                 run["controller_options"])  # fmt: skip
    node = ControllerNode(controller, controller_bus.send, run["ts"], stale_samples=1000,
                          clock=time.monotonic)  # the clock `canloop controller` uses
    stop = threading.Event()
    worker = threading.Thread(target=serve, args=(controller_bus, node, stop), daemon=True)
    worker.start()
    try:
        frames = read_log(log).frames
        # 5x real time and 2 s of quiet before the capture ends: margins that hold on a loaded
        # 2-core machine (the answers are matched by counter, not by arrival time)
        captured = replay_onto(frames, player, capture, speed=5.0, settle_quiet=2.0)
    finally:
        stop.set()
        worker.join(5.0)
        for bus in (controller_bus, player, capture):
            bus.shutdown()
    recorded, live = sample_table(frames), replayed_table(captured)
    comparison = compare_tables(recorded, live)
    assert comparison.counts[Outcome.MATCH] == 40, live.defects
    assert node.stats.finished  # the replayed FINISHED frame ended the controller's loop
    assert live.defects == {}
