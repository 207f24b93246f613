"""Attacks and faults on a real SocketCAN vcan0 (User-Mode Linux) with can-utils: a forged
command, stale answers from a frozen controller, a ``cangen`` flood, killed processes, and --
with SecOC on -- forged and replayed authenticated pairs and a forged FINISHED.

One guest boot runs tests/uml_fault_checks.py; the assertions here read its JSON result and
the run folders it left on the shared filesystem. Real-time bounds are the documented ones
(docs/reliability.md) with generous margins for a loaded 2-core host. Skips when UML is
unusable, fails instead when CANLOOP_REQUIRE_UML=1 (CI).
"""

from __future__ import annotations

import json
import signal
from collections import Counter
from pathlib import Path

import can
import numpy as np
import pytest
import uml_fault_checks as checks
from uml_support import bench_json, boot_guest, run_json, section

from can_bridge.codec import Authenticator, Codec, Decoded, RunState, SecOCKey
from core.runlog import read_signals
from dbc import load_database

REPO = Path(__file__).resolve().parents[1]
GUEST_SCRIPT = REPO / "tests" / "uml_fault_checks.py"
GUEST_TIMEOUT = 1500.0  # s; ~4.5 min on an idle 2-core box
MARGIN = 0.5  # s added to every wall-clock bound (a loaded VM's scheduler)

#: the test that boots the guest (module fixture) waits for it: pytest-timeout above its bound
pytestmark = [pytest.mark.uml, pytest.mark.timeout(GUEST_TIMEOUT + 300)]


@pytest.fixture(scope="module")
def guest(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    return boot_guest(tmp_path_factory, GUEST_SCRIPT, "uml-faults", GUEST_TIMEOUT)


def assert_status_consistent(check: dict, folder: Path) -> dict:
    """Exit code, run.json and bench.json agree; a faulted run says why."""
    assert (folder / "bench.json").is_file(), (
        f"no bench.json, exit code {check['returncode']}: {check['stderr'][-2000:]}")
    summary, run = bench_json(folder), run_json(folder)
    assert run["status"] == summary["status"] and run["end_reasons"] == summary["end_reasons"]
    assert run["completed"] is (summary["status"] == "completed")
    expected = {"completed": 0, "faulted": 3}[summary["status"]]
    assert check["returncode"] == expected, check["stderr"]
    assert bool(summary["end_reasons"]) is (summary["status"] == "faulted")
    return summary


def heartbeat_times(log: Path) -> dict[int, float]:
    """Wall time of each RUNNING heartbeat by sample index (real time: time.time())."""
    codec, times = Codec(), {}
    for msg in can.LogReader(log):
        decoded = codec.decode_stateless(msg)
        if isinstance(decoded, Decoded) and decoded.message_name == "BenchControl" and (
            decoded.signals["RunState"] == RunState.RUNNING
        ):
            times[int(decoded.signals["SampleIndex"])] = msg.timestamp
    return times


def forged_frames_read(log: Path, last_sample: int) -> int:
    """ControlCommands asking for the forged speed, logged before the heartbeat of
    ``last_sample`` (the plant still read them during the run)."""
    codec, count = Codec(), 0
    for msg in can.LogReader(log):
        decoded = codec.decode_stateless(msg)
        if not isinstance(decoded, Decoded):
            continue
        if decoded.message_name == "BenchControl" and decoded.signals["SampleIndex"] >= last_sample:
            break
        count += (decoded.message_name == "ControlCommand"
                  and decoded.signals["SpeedCmd"] == checks.FORGED_SPEED)  # fmt: skip
    return count


def test_kernel_filters_of_the_bench_sockets(guest: dict[str, dict]) -> None:
    check = section(guest, "filters")
    seen = {name: [tuple(item) for item in frames] for name, frames in check["seen"].items()}
    assert seen["plant"] == [(0x100, False), (0x300, False)]
    assert seen["controller"] == [(0x110, False)]
    assert seen["bench"] == [(0x100, False), (0x110, False), (0x300, False)]
    # inverted filters, joined: everything but the DBC's standard ids
    assert seen["foreign"] == [(0x001, False), (0x12345678, True), (0x7FF, False)]
    assert check["dropped"] == {"plant": 0, "controller": 0, "bench": 0, "foreign": 0}


def test_forged_commands_are_never_applied(guest: dict[str, dict]) -> None:
    check = section(guest, "forged")
    folder = Path(check["folder"])
    summary = assert_status_consistent(check, folder)
    # cansend takes 0.5-1.5 s per frame in the guest: the attacker follows the newest heartbeat
    assert check["forged_sent"] >= 3
    limit = summary["plausibility"]["limits"]["max_speed"]
    assert limit < checks.FORGED_SPEED
    speed_cmd = read_signals(folder)["speed_cmd"]
    assert speed_cmd.max() <= limit  # 25 m/s never reached the plant's actuators
    # the forged frames the plant read were refused -- a forged counter is out of sequence
    # (the E2E receiver does not follow it), one that matched would fail plausibility (or,
    # overtaken by the real command before the sample ended, make that one a counter repeat)
    # -- and they cost no real command. cansend's start-up in the guest is slow (about a
    # second under load), so some forged frames land after the run's last sample: "read" are
    # those the log holds before the last sample's heartbeat.
    read = forged_frames_read(folder / "bus.log", checks.FORGED_STEPS - 1)
    assert read >= 3, read
    refused = summary["implausible_commands"] + summary["plant_rejections"]["counter"]
    assert refused >= read
    # a real command is lost only where a forgery won the race for the next counter (then
    # plausibility refused it: without SecOC, off here, nothing else can tell them apart) or
    # where it came too late (the guest on a loaded host: counted as late answers)
    late = int(summary["timing"]["late_answers"])
    assert summary["missed_commands"] <= summary["implausible_commands"] + late


def test_stale_answers_of_a_frozen_controller_are_not_applied(guest: dict[str, dict]) -> None:
    check = section(guest, "stale")
    folder = Path(check["folder"])
    summary = assert_status_consistent(check, folder)
    assert summary["status"] == "faulted"
    assert "no valid command" in summary["plant_safe_stop_reason"]
    period = 1.0 / checks.STALE_RATE
    stop = round(summary["plant_safe_stop_at"] / 0.1)  # sample index (simulated Ts = 0.1 s)
    beats = heartbeat_times(folder / "bus.log")
    # the stated bound: the 4th period without a fresh command (+ margin for the VM)
    assert beats[stop] <= check["stopped_at"] + 4 * period + MARGIN
    signals = read_signals(folder)
    assert (signals["speed_cmd"][stop:] == 0.0).all()  # the backlog after SIGCONT: not applied
    assert summary["samples"] == checks.STALE_STEPS


def test_a_cangen_flood_neither_freezes_the_loop_nor_loses_frames_silently(
    guest: dict[str, dict],
) -> None:
    check = section(guest, "flood")
    folder = Path(check["folder"])
    summary = assert_status_consistent(check, folder)
    timing = summary["timing"]
    assert timing["stall_bound_ms"] == pytest.approx(3e3 / checks.FLOOD_RATE)
    # never frozen for the flood's 3 s: within the 300 ms stall bound on an idle host; the
    # margin is for this loaded 2-core one (measured: 0 ms idle, up to 411 ms under load)
    assert timing["max_stall_ms"] <= timing["stall_bound_ms"] + 2 * MARGIN * 1e3, timing
    assert bool(summary["warnings"]) is (timing["loop_stalls"] > 0)
    assert summary["plant_rejections"]["unknown_id"] == 0  # kernel filter: never in Python
    assert summary["samples"] == checks.FLOOD_STEPS
    # every bench frame is in the log: the recorder's bench-frame socket is kernel-filtered to
    # the DBC's ids, so the flood cannot overflow it; the foreign-frame socket may overflow
    # (counted: thousands on an idle host; none in a guest so slow that cangen sent little)
    database = load_database()
    answers = {m.frame_id for m in database.messages if m.senders == ["Controller"]}
    plant = {m.frame_id for m in database.messages} - answers
    logged = [m.arbitration_id for m in can.LogReader(folder / "bus.log")]
    assert len(logged) == summary["frames_logged"]
    dropped = summary["dropped_frames"]
    assert dropped["recorder"] == 0
    assert isinstance(dropped["recorder_foreign"], int) and dropped["recorder_foreign"] >= 0
    assert sum(i in plant for i in logged) == checks.FLOOD_STEPS * 7 + 1  # + final heartbeat
    answered = checks.FLOOD_STEPS - summary["missed_commands"]  # late answers are logged too
    assert sum(i in answers for i in logged) >= 3 * answered
    flood_logged = sum(1 for i in logged if i == checks.FLOOD_ID)
    assert flood_logged > 0  # the flood happened, and the recorder saw it
    print(f"\nflood: {flood_logged} flood frames logged, {dropped['recorder_foreign']} dropped, "
          f"max lateness {timing['max_stall_ms']:.0f} ms, jitter p99 {timing['jitter_p99_ms']:.1f} "
          f"ms, missed {summary['missed_commands']}, status {summary['status']}")


def test_controller_exits_when_its_plant_is_killed(guest: dict[str, dict]) -> None:
    check = section(guest, "kill_plant")
    assert check["plant_returncode"] == -signal.SIGKILL
    assert check["returncode"] == 3, check["stderr"]
    report = json.loads(check["stdout"].strip().splitlines()[-1])
    assert report["exit_reason"].startswith("plant lost: no pose frames for")
    assert "canloop: controller exits: plant lost" in check["stderr"]
    assert checks.PLANT_TIMEOUT <= check["exited_after"] <= checks.PLANT_TIMEOUT + 3 * MARGIN


def test_controller_exits_when_the_bench_is_killed(guest: dict[str, dict]) -> None:
    check = section(guest, "kill_parent")
    assert check["returncode"] == -signal.SIGKILL
    assert not check["controller_alive"]
    assert check["exited_after"] <= 2.0 + MARGIN  # parent checked every quarter period


def test_a_killed_controller_ends_the_run_faulted(guest: dict[str, dict]) -> None:
    check = section(guest, "kill_controller")
    folder = Path(check["folder"])
    summary = assert_status_consistent(check, folder)
    assert summary["status"] == "faulted"
    reasons = summary["end_reasons"]
    assert any(r.startswith(f"controller process exited with code {-signal.SIGKILL}")
               for r in reasons), reasons  # fmt: skip
    assert any(r.startswith("plant safe stop") for r in reasons), reasons
    assert summary["samples"] == checks.KILL_STEPS
    stop = round(summary["plant_safe_stop_at"] / 0.1)
    assert stop == checks.KILL_AT + 3  # lockstep: the 4th sample without a command
    assert "canloop: run faulted:" in check["stderr"]
    speed = read_signals(folder)["speed_cmd"]
    assert (speed[stop:] == 0.0).all() and np.all(speed[checks.KILL_AT - 5:checks.KILL_AT] > 0)



def test_a_replaced_controller_process_ends_the_run_faulted(guest: dict[str, dict]) -> None:
    """--faults replace@K over vcan0 with SecOC on: the bench SIGKILLs its controller process
    and starts a new one holding the key. Its commands authenticate and arrive in time (the
    lockstep plant waits), so nothing but its ControllerSession identity tells."""
    check = section(guest, "replace_controller")
    folder = Path(check["folder"])
    summary = assert_status_consistent(check, folder)
    assert summary["status"] == "faulted" and summary["auth"] == "on"
    reasons = summary["end_reasons"]
    assert len(reasons) == 1, reasons
    assert reasons[0].startswith(f"controller replaced at sample {checks.REPLACE_AT}: session 0x")
    sessions = summary["controller_sessions"]
    assert sessions["replacements"] == 1 and len(sessions["identities"]) == 2
    assert sessions["announcements"] == checks.REPLACE_STEPS
    assert summary["missed_commands"] == 0 and summary["plant_safe_stop_at"] is None
    assert not any(summary["plant_rejections"].values())
    assert "canloop: run faulted: controller replaced" in check["stderr"]


# ---------------------------------------------------------------- SecOC on (--auth on)


def classify_command_pairs(log: Path, key_hex: str) -> tuple[dict[int, tuple[float, float]],
                                                              Counter[str]]:  # fmt: skip
    """Every (ControlCommand, ControlCommandAuth) pair of the log -- a command directly
    followed by an authenticator PDU, as the receiver pairs them -- judged with the key and
    the MAC primitive alone (not the bench's receiver): a wrong MAC is a forgery; a valid MAC
    over a freshness value seen before is a replay; else it is the real controller's answer
    to the sample its freshness names. Frames not so paired are counted as "unpaired".
    Returns those answers (steering, speed) by sample and the counts by kind."""
    codec = Codec()
    layout = codec.secured["ControlCommand"]
    authenticator = Authenticator(SecOCKey(bytes.fromhex(key_hex)))
    real: dict[int, tuple[float, float]] = {}
    kinds: Counter[str] = Counter()
    command: can.Message | None = None
    for msg in can.LogReader(log):
        if msg.arbitration_id == layout.secured.frame_id:
            kinds["unpaired"] += command is not None
            command = msg
            continue
        if msg.arbitration_id != layout.pdu.frame_id:
            continue
        if command is None:
            kinds["unpaired"] += 1
            continue
        pdu = codec.decode_stateless(msg)
        secured = codec.decode_stateless(command)
        assert isinstance(pdu, Decoded) and isinstance(secured, Decoded)  # E2E-valid: all
        freshness, mac = layout.pdu_fields(pdu.signals)  # < 2^16 samples: the full value
        payload, command = bytes(command.data), None
        if authenticator.mac(layout.secoc_data_id, payload, freshness, layout.mac_bits) != mac:
            kinds["forged"] += 1
        elif freshness in real:
            kinds["replayed"] += 1
        else:
            kinds["real"] += 1
            real[freshness] = (secured.signals["SteeringAngleCmd"], secured.signals["SpeedCmd"])
    return real, kinds


def nonzero(counts: dict[str, int]) -> dict[str, int]:
    return {reason: n for reason, n in counts.items() if n}


def test_secoc_attacks_over_vcan0_are_never_applied_and_cost_nothing(
    guest: dict[str, dict],
) -> None:
    """--auth on (key from a file; the controller process gets it through its environment):
    forged pairs (wrong key), replays of candump-captured authentic pairs and a forged
    FINISHED, all sent with cansend ahead of the real frames. None is applied, each is
    rejected by reason, the real controller's every command is applied, and it answers to the
    end.

    cansend needs about 0.7 s per frame in the guest, so the real answer often lands between
    the two frames of an attack pair: then the receiver drops the held attack frame when the
    real one arrives and finds no frame for the late attack PDU -- both halves rejected as
    ``unauthenticated`` -- and the real pair, back to back from one process, still verifies.
    An attack pair that stays together is rejected as ``mac`` (forged) or ``freshness``
    (replayed)."""
    check = section(guest, "secoc")
    folder = Path(check["folder"])
    summary = assert_status_consistent(check, folder)
    run = run_json(folder)
    sent = check["sent"]
    forged, replayed = len(sent["forged"]), len(sent["replayed"])
    assert summary["auth"] == "on"
    # the attacks happened: candump caught a pair for every counter value, and cansend kept
    # up with some samples of each window (a process start per frame is slow in the guest)
    assert len(check["captured"]) == 16
    assert forged >= 4 and replayed >= 4 and len(sent["finished"]) == 1
    # the log, judged with the key: the real answers, and the attack pairs that stayed together
    real, kinds = classify_command_pairs(folder / "bus.log", check["key_hex"])
    assert kinds["real"] == checks.SECOC_STEPS and sorted(real) == list(range(checks.SECOC_STEPS))
    split = forged + replayed - kinds["forged"] - kinds["replayed"]
    assert kinds["unpaired"] == 2 * split
    # none applied, no real command lost: the plant's command of every sample is the real
    # controller's answer to that sample
    assert summary["missed_commands"] == 0 and summary["plant_safe_stop_at"] is None
    signals = read_signals(folder)
    applied = list(zip(signals["steering_cmd"], signals["speed_cmd"], strict=True))
    assert applied == [real[k] for k in range(checks.SECOC_STEPS)]
    assert (checks.FORGED_STEERING, checks.FORGED_SECOC_SPEED) not in applied
    # every attack frame rejected and counted by reason, in bench.json and run.json alike
    expected = nonzero({"mac": kinds["forged"], "freshness": kinds["replayed"],
                        "unauthenticated": 2 * split})  # fmt: skip
    assert nonzero(summary["plant_rejections"]) == expected
    assert run["rejected_frames"]["plant"] == expected
    # the forged FINISHED: rejected by the controller (a wrong MAC, or split by the next real
    # heartbeat pair), which answered every sample to the end
    assert run["rejected_frames"]["controller"] in ({"mac": 1}, {"unauthenticated": 2})
    assert summary["controller_samples"] == checks.SECOC_STEPS
    assert summary["controller_exit_reason"] == ""
    assert summary["status"] == "completed" and check["returncode"] == 0
    slowest = max(seconds for attacks in sent.values() for _, seconds in attacks)
    print(f"\nsecoc: {forged} forged, {replayed} replayed pairs ({split} split by a real "
          f"pair), 1 forged FINISHED: all rejected {expected}, controller "
          f"{run['rejected_frames']['controller']}; {checks.SECOC_STEPS} real commands "
          f"applied; slowest cansend pair {slowest:.2f} s; guest {check['guest_seconds']:.0f} s")
