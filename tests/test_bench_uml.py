"""The multi-process CAN bench on real SocketCAN (vcan0 in User-Mode Linux), can-utils interop,
the watchdogs with real separate processes, and SIGTERM to ``canloop run``.

One guest boot runs tests/uml_bench_checks.py (every bench process, candump and canplayer);
the assertions here read its JSON result and the run folders and bus logs it left on the
shared filesystem. The ``uml`` tests skip when UML is unusable, and fail instead when
CANLOOP_REQUIRE_UML=1 (CI). The SIGTERM test needs no guest (virtual bus).
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from collections.abc import Iterable
from pathlib import Path

import can
import numpy as np
import pytest
import uml_bench_checks as guest_checks
from uml_support import bench_json, boot_guest, run_json, section

from can_bridge.codec import (
    Authenticator,
    Codec,
    ControlMode,
    Decoded,
    DiagnosticStatus,
    RunState,
    SampleKind,
    SecOCKey,
)
from core.runlog import read_signals
from dbc import DBC_PATH, load_database
from fmu.variables import BY_NAME

REPO = Path(__file__).resolve().parents[1]
GUEST_SCRIPT = REPO / "tests" / "uml_bench_checks.py"
GUEST_TIMEOUT = 1200.0  # s; the guest's checks take ~60 s on an idle 2-core box, ~10 min loaded
#: the test that boots the guest (module fixture) waits for it: pytest-timeout above its bound
pytestmark = pytest.mark.timeout(GUEST_TIMEOUT + 300)
FRAMES_PER_SAMPLE = 11  # 3 pose + 3 reference + command + session + 2 diagnostics + heartbeat
PLANT_FRAMES_PER_SAMPLE = 7  # heartbeat + pose + reference: what the plant sends alone
TS = 0.1  # s, the paper scenario's sample period
DECEL_MAX = float(BY_NAME["decel_max"].start)  # m/s^2, the plant's deceleration limit
# Speed process noise of the plant: per-sample std q sqrt(Ts); 5 sigma bounds one step.
SPEED_STEP_NOISE = 5.0 * float(BY_NAME["process_noise_speed"].start) * math.sqrt(TS)  # m/s
# Standstill: the lagged speed under process noise wanders by ~1e-3 m/s std; 10x that.
STANDSTILL_SPEED = 0.01  # m/s
# Hz: the SIGTERM test's run would last ~50 s; the signal comes after ~1 s (first log block).
# Slow enough that the controller's 3-period input watchdog (150 ms) stays quiet.
SIGTERM_RATE = 20.0
STARTUP_TIMEOUT = 120.0  # s for the run to write its first log block


@pytest.fixture(scope="module")
def guest(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    """Boot one guest that runs every bench check; its JSON results (work dir under 'work')."""
    return boot_guest(tmp_path_factory, GUEST_SCRIPT, "uml-bench", GUEST_TIMEOUT)


def frames(log: Path) -> list[can.Message]:
    return list(can.LogReader(log))


def id_and_data(messages: Iterable[can.Message]) -> list[tuple[int, str]]:
    return [(m.arbitration_id, bytes(m.data).hex()) for m in messages]


def ids_by_sample(messages: Iterable[can.Message]) -> tuple[dict[int, list[int]], list[Decoded]]:
    """Frame ids per sample index: a plant frame belongs to the latest RUNNING heartbeat's
    sample, an answer to the latest sample with its counter; the heartbeats at the end."""
    codec = Codec()
    by_sample: dict[int, list[int]] = {}
    heartbeats: list[Decoded] = []
    current = -1
    for msg in messages:
        decoded = codec.decode_stateless(msg)
        assert isinstance(decoded, Decoded), decoded
        kind = codec.kind_of(decoded.message_name)
        if kind is SampleKind.BENCH:
            heartbeats.append(decoded)
            if decoded.signals["RunState"] == RunState.RUNNING:
                current = int(decoded.signals["SampleIndex"])
                assert decoded.counter == current % 16
                by_sample.setdefault(current, []).append(msg.arbitration_id)
            continue
        if kind in (SampleKind.POSE, SampleKind.REFERENCE):
            sample = current
        else:  # an answer: the latest published sample with its counter
            sample = current - (current - decoded.counter) % 16
        assert sample >= 0 and decoded.counter == sample % 16, (decoded, current)
        by_sample.setdefault(sample, []).append(msg.arbitration_id)
    return by_sample, heartbeats


def authenticator_pdus() -> set[str]:
    """The SecOC authenticator PDUs: on the bus only with --auth on (off in these tests)."""
    return {layout.pdu.name for layout in Codec().secured.values()}


def all_frame_ids() -> list[int]:
    pdus = authenticator_pdus()
    return sorted(m.frame_id for m in load_database().messages if m.name not in pdus)


def plant_frame_ids() -> list[int]:
    """The frames the plant sends each sample (heartbeat, pose, reference)."""
    answers = {"ControlCommand", "ControllerSession", "ControllerErrors", "ControllerSurfaces",
               *authenticator_pdus()}
    return sorted(m.frame_id for m in load_database().messages if m.name not in answers)


def status_bits(signals: dict[str, np.ndarray]) -> np.ndarray:
    """The status column as ints; NaN (no diagnostics for that sample) as 0."""
    return np.nan_to_num(signals["status"], nan=0.0).astype(int)


def assert_log_closed(log: Path, messages: list[can.Message]) -> None:
    """Every line of the file is a frame LogReader read back; the last line is complete."""
    text = log.read_text()
    assert text.endswith("\n")
    assert len(messages) == len(text.splitlines())


# ---------------------------------------------------------------- lockstep over vcan0


@pytest.mark.uml
@pytest.mark.parametrize("law", guest_checks.LAWS)
def test_lockstep_run_over_vcan0_is_clean(guest: dict[str, dict], law: str) -> None:
    check = section(guest, f"lockstep_{law}")
    assert check["returncode"] == 0, check["stderr"]
    summary = bench_json(Path(check["folder"]) / "can")
    assert (summary["interface"], summary["channel"]) == ("socketcan", guest_checks.CHANNEL)
    assert summary["samples"] == guest_checks.STEPS
    assert summary["missed_commands"] == 0
    assert summary["plant_safe_stop_at"] is None
    assert not any(summary["plant_rejections"].values())
    assert summary["plant_listener_errors"] == []
    assert summary["frames_logged"] == guest_checks.STEPS * FRAMES_PER_SAMPLE + 1
    assert run_json(Path(check["folder"]) / "can")["completed"] is True


@pytest.mark.uml
def test_lockstep_over_vcan0_is_authenticated_by_default(guest: dict[str, dict]) -> None:
    """SecOC is on by default on socketcan: every command and heartbeat carries its
    authenticator PDU, both processes verify them, and the log verifies with the key."""
    check = section(guest, "lockstep_auth")
    assert check["returncode"] == 0, check["stderr"]
    folder = Path(check["folder"])
    summary = bench_json(folder)
    assert summary["auth"] == "on" and summary["missed_commands"] == 0
    assert not any(summary["plant_rejections"].values())
    steps = guest_checks.AUTH_STEPS
    assert summary["frames_logged"] == steps * (FRAMES_PER_SAMPLE + 3) + 2  # + 3 PDUs
    key = SecOCKey(bytes.fromhex(guest_checks.AUTH_KEY_HEX))
    verifier = Codec(authenticator=Authenticator(key))
    results = [verifier.decode(frame) for frame in can.LogReader(folder / "bus.log")]
    assert verifier.rejections.total() == 0
    assert sum(isinstance(r, Decoded) and r.message_name == "ControlCommand"
               for r in results) == steps  # fmt: skip


@pytest.mark.uml
@pytest.mark.parametrize("law", guest_checks.LAWS)
def test_vcan0_bus_log_has_every_frame(guest: dict[str, dict], law: str) -> None:
    log = Path(section(guest, f"lockstep_{law}")["folder"]) / "can" / "bus.log"
    messages = frames(log)
    assert_log_closed(log, messages)
    assert len(messages) == guest_checks.STEPS * FRAMES_PER_SAMPLE + 1
    by_sample, heartbeats = ids_by_sample(messages)
    assert sorted(by_sample) == list(range(guest_checks.STEPS))
    for ids in by_sample.values():
        assert sorted(ids) == all_frame_ids()
    last = heartbeats[-1].signals
    assert (last["RunState"], last["SampleIndex"]) == (RunState.FINISHED, guest_checks.STEPS)
    # the bench's own checks (CRC, per-id alive counter, ranges) pass on the log in order
    codec = Codec()
    assert all(isinstance(codec.decode(m), Decoded) for m in messages)
    assert codec.rejections.total() == 0


@pytest.mark.uml
@pytest.mark.parametrize("law", guest_checks.LAWS)
def test_cantools_decode_reads_every_logged_frame(guest: dict[str, dict], law: str) -> None:
    log = Path(section(guest, f"lockstep_{law}")["folder"]) / "can" / "bus.log"
    with log.open() as stdin:
        out = subprocess.run([sys.executable, "-m", "cantools", "decode", "--single-line",
                              str(DBC_PATH)], stdin=stdin, capture_output=True, text=True,
                             check=True, timeout=120).stdout  # fmt: skip
    names = {message.name for message in load_database().messages}
    decoded = [line.split(" :: ", 1)[1] for line in out.splitlines()]
    assert len(decoded) == len(frames(log))
    assert all(text.split("(", 1)[0] in names for text in decoded)


@pytest.mark.uml
@pytest.mark.parametrize("law", guest_checks.LAWS)
def test_vcan0_run_equals_in_process_runs_bit_for_bit(guest: dict[str, dict], law: str) -> None:
    folder = Path(section(guest, f"lockstep_{law}")["folder"])
    over_vcan = read_signals(folder / "can")
    virtual = read_signals(folder / "virtual")  # run_bench on the in-process virtual bus
    sim = read_signals(folder / "sim")  # canloop.sim.run_closed_loop(quantize=True)
    assert len(over_vcan["t"]) == guest_checks.STEPS
    for name, column in over_vcan.items():
        # exact: same scenario, seed and law, DBC quantisation on both sides
        assert np.array_equal(column, virtual[name], equal_nan=True), name
        if name != "omega_cmd":  # not on the bus: NaN in CAN runs, the law's value in sim
            assert np.array_equal(column, sim[name], equal_nan=True), name
    assert np.isnan(over_vcan["omega_cmd"]).all() and np.isfinite(sim["omega_cmd"]).all()


# ---------------------------------------------------------------- can-utils interop


@pytest.mark.uml
@pytest.mark.parametrize("law", guest_checks.LAWS)
def test_candump_captures_the_bench(guest: dict[str, dict], law: str) -> None:
    check = section(guest, f"lockstep_{law}")
    folder = Path(check["folder"])
    # candump -n N exits by itself only after it has seen all N frames of the run
    assert check["candump_exited_by_itself"] and check["candump_returncode"] == 0
    dumped = frames(folder / "candump.log")
    assert {m.channel for m in dumped} == {guest_checks.CHANNEL}
    assert id_and_data(dumped) == id_and_data(frames(folder / "can" / "bus.log"))


@pytest.mark.uml
def test_canplayer_replays_a_bench_log(guest: dict[str, dict]) -> None:
    check = section(guest, "canplayer")
    assert check["returncode"] == 0, check["stderr"]
    logged = id_and_data(frames(Path(check["log"])))
    assert [(can_id, data) for can_id, data, _ in check["received"]] == logged
    # replayed frames are bit-identical: E2E CRC, alive counters and ranges all pass
    assert not any(rejected for _, _, rejected in check["received"])
    assert not any(check["rejections"].values())


# ---------------------------------------------------------------- real time over vcan0


@pytest.mark.uml
@pytest.mark.parametrize("rate", list(guest_checks.REALTIME_RUNS))
def test_realtime_run_over_vcan0(guest: dict[str, dict], rate: float,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    check = section(guest, f"realtime_{rate:g}")
    summary = bench_json(check["folder"])
    if rate == 10.0:  # 300 ms bounds: no stall of the guest comes near them
        assert check["returncode"] == 0, check["stderr"]
    else:  # 30 ms at 100 Hz: a stall or a safe stop may happen; then it is reported (exit 3)
        assert check["returncode"] == (0 if summary["status"] == "completed" else 3)
        assert bool(summary["end_reasons"]) is (summary["status"] == "faulted")
    timing = summary["timing"]
    assert summary["samples"] == guest_checks.REALTIME_RUNS[rate]
    assert timing["period_ms"] == pytest.approx(1e3 / rate)
    for name in ("jitter", "latency"):  # sanity only: no speed assertion
        values = [timing[f"{name}_{p}_ms"] for p in ("p50", "p99", "max")]
        assert all(math.isfinite(v) and v >= 0.0 for v in values) and values == sorted(values)
    log = Path(check["folder"]) / "bus.log"
    messages = frames(log)
    assert_log_closed(log, messages)
    assert len(messages) == summary["frames_logged"]
    signals = read_signals(Path(check["folder"]))
    stopped = (status_bits(signals) & DiagnosticStatus.PLANT_SAFE_STOP) != 0
    if rate == 10.0:  # a 300 ms watchdog: no stall of the guest comes near it
        assert summary["plant_safe_stop_at"] is None, summary["plant_safe_stop_reason"]
        assert not stopped.any()
    elif summary["plant_safe_stop_at"] is not None:  # 30 ms at 100 Hz: if it fired, it shows
        stop = round(summary["plant_safe_stop_at"] / TS)
        assert stopped[stop:].all() and not stopped[:stop].any()
        assert (signals["speed_cmd"][stop:] == 0.0).all()
    with capsys.disabled():
        print(f"\nUML vcan0 real time {timing['period_ms']:.0f} ms: jitter p50/p99 "
              f"{timing['jitter_p50_ms']:.3f}/{timing['jitter_p99_ms']:.3f} ms, latency p50/p99 "
              f"{timing['latency_p50_ms']:.3f}/{timing['latency_p99_ms']:.3f} ms, "
              f"late answers {timing['late_answers']:.0f}, missed {summary['missed_commands']}, "
              f"safe stop: {summary['plant_safe_stop_reason'] or 'none'}")


# ---------------------------------------------------------------- watchdogs, real processes


@pytest.mark.uml
def test_plant_safe_stop_when_the_controller_process_dies(guest: dict[str, dict]) -> None:
    check = section(guest, "plant_watchdog")
    assert check["returncode"] == 3, check["stderr"]  # a faulted run (docs/reliability.md)
    assert check["stderr"].startswith("canloop: run faulted: plant safe stop at t =")
    assert check["controller_returncode"] == -signal.SIGKILL
    assert check["commands_before_kill"] == guest_checks.KILL_AFTER
    summary = bench_json(check["folder"])
    assert summary["status"] == run_json(check["folder"])["status"] == "faulted"
    assert summary["samples"] == guest_checks.WATCHDOG_STEPS
    assert "no valid command" in summary["plant_safe_stop_reason"]
    signals = read_signals(Path(check["folder"]))
    stop = round(summary["plant_safe_stop_at"] / TS)
    # the controller answered at least KILL_AFTER samples; the stop follows > 3 silent ones
    assert stop >= guest_checks.KILL_AFTER + 3
    after = slice(stop, None)
    assert (signals["speed_cmd"][after] == 0.0).all()
    assert (signals["steering_cmd"][after] == signals["steering_cmd"][stop - 1]).all()  # held
    assert (status_bits(signals)[after] & DiagnosticStatus.PLANT_SAFE_STOP).all()
    speed = signals["speed_true"][stop:]
    assert speed[0] > 1.0  # it was driving when the controller died (paper ramp: 3 m/s)
    assert (np.diff(speed) >= -DECEL_MAX * TS - SPEED_STEP_NOISE).all()  # within the limit
    assert (np.diff(speed) <= SPEED_STEP_NOISE).all()  # never speeds up
    assert abs(speed[-1]) < STANDSTILL_SPEED
    # the bus log is complete and closed: every sample's plant frames, the final heartbeat
    log = Path(check["folder"]) / "bus.log"
    messages = frames(log)
    assert_log_closed(log, messages)
    assert len(messages) == summary["frames_logged"]
    by_sample, heartbeats = ids_by_sample(messages)
    assert sorted(by_sample) == list(range(guest_checks.WATCHDOG_STEPS))
    plant_ids = plant_frame_ids()
    for k, ids in by_sample.items():
        assert sorted(i for i in ids if i in plant_ids) == plant_ids, k
    assert heartbeats[-1].signals["RunState"] == RunState.FINISHED


@pytest.mark.uml
def test_controller_commands_safe_stop_when_inputs_go_silent(guest: dict[str, dict]) -> None:
    check = section(guest, "controller_watchdog")
    assert check["returncode"] == 130, check["stderr"]  # ended by SIGTERM
    report = json.loads(check["stdout"].strip().splitlines()[-1])
    fed = guest_checks.FED_SAMPLES
    assert report["samples"] == fed and not any(report["rejections"].values())
    commands = check["commands"]
    tracking, safe = commands[:fed], commands[fed:]
    assert [c["mode"] for c in tracking] == [ControlMode.TRACKING] * fed
    assert [c["counter"] for c in tracking] == list(range(fed))
    assert len(safe) >= guest_checks.SAFE_STOP_FRAMES
    assert report["watchdog_stops"] >= len(safe)
    held = tracking[-1]["steering_angle"]
    assert held != 0.0  # the fed lateral offset makes the law steer, so "held" means something
    for k, command in enumerate(safe):
        assert command["mode"] == ControlMode.SAFE_STOP
        assert command["speed"] == 0.0 and command["steering_angle"] == held
        assert command["counter"] == (fed + k) % 16  # a valid E2E sequence for the plant


# ---------------------------------------------------------------- SIGTERM (no guest)


def test_sigterm_mid_run_keeps_a_complete_log(tmp_path: Path) -> None:
    """SIGTERM while `canloop run` is in its loop: exit 130, every logged sample's frames in a
    closed bus log, the run folder written with completed = false."""
    folder = tmp_path / "run"
    log = folder / "bus.log"
    proc = subprocess.Popen([sys.executable, "-m", "canloop", "run", "--scenario", "paper",
                             "--law", "lyapunov", "--mode", "realtime", "--speedup",
                             repr(SIGTERM_RATE * 0.1), "--no-plots", "-o", str(folder)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=REPO)  # fmt: skip
    try:
        # the writer's first 8 KiB block (~19 samples) shows the loop is running; the whole
        # run would take ~50 s of wall-clock pacing, so the signal lands mid-run
        deadline = time.monotonic() + STARTUP_TIMEOUT
        while not (log.is_file() and log.stat().st_size > 0) and proc.poll() is None:
            assert time.monotonic() < deadline, "the run wrote no bus log"
            time.sleep(0.01)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=STARTUP_TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    meta = run_json(folder)
    assert meta["completed"] is False
    rows = len(read_signals(folder)["t"])
    assert 0 < rows < meta["samples_planned"]
    messages = frames(log)
    assert_log_closed(log, messages)
    assert len(messages) == bench_json(folder)["frames_logged"]
    by_sample, heartbeats = ids_by_sample(messages)
    for k in range(rows):  # a sample in signals.csv has all its frames in the log
        assert set(by_sample[k]) == set(all_frame_ids()), k
        assert sorted(i for i in by_sample[k] if i in plant_frame_ids()) == plant_frame_ids(), k
    assert heartbeats[-1].signals["RunState"] != RunState.RUNNING  # the end was announced
    assert "run folder" in out
