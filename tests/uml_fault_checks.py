"""Attacks and faults on a real SocketCAN vcan0 with can-utils, run INSIDE one UML guest by
tests/test_faults_uml.py; writes one JSON result file, leaves the run folders in WORK_DIR.

Usage (in the guest):  python tests/uml_fault_checks.py RESULT.json WORK_DIR

Checks (each records what it saw; the host-side tests assert on it):

- ``filters``: ``cansend`` frames of bench and foreign ids; what each bench socket receives;
- ``forged``: ``canloop run`` in real time over vcan0 while an attacker on the bus answers
  every heartbeat with a forged ControlCommand for the next sample (valid E2E CRC and counter,
  from the public DBC) asking for 25 m/s, sent with ``cansend``;
- ``stale``: ``canloop run`` in real time at 50 Hz; its controller process is SIGSTOPped for
  STALE_PAUSE seconds, then SIGCONTed (it answers its backlog of old samples);
- ``flood``: ``cangen vcan0 -I 1 -g 0`` for FLOOD_SECONDS during a real-time run at 10 Hz;
- ``kill_plant``: ``canloop plant`` SIGKILLed under a ``canloop controller --plant-timeout``;
- ``kill_parent``: ``canloop run`` (which spawned its controller) SIGKILLed;
- ``kill_controller``: ``canloop run --faults kill@K`` (the bench SIGKILLs its controller);
- ``replace_controller``: ``canloop run --auth on --faults replace@K`` (lockstep): the bench
  SIGKILLs its controller process and starts a new one, which holds the key;
- ``secoc``: ``canloop run --auth on --key-file KEY`` in real time while an attacker on the bus
  (i) captures authentic (ControlCommand, ControlCommandAuth) pairs with ``candump``, (ii)
  ``cansend``s forged pairs built from the public DBC with a wrong key, asking for an
  in-range command (so only SecOC can refuse it), (iii) ``cansend``s the captured pairs again
  later, each with the alive counter of the next sample, and (iv) ``cansend``s a forged
  BenchControl FINISHED with a wrong-key MAC. Every attack frame goes out ahead of the real
  answer (the counter of the next sample) and stops well before the run's end.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import can
from uml_guest_support import (
    PROCESS_TIMEOUT,
    STARTUP_TIMEOUT,
    Check,
    canloop,
    completed,
    run_checks,
)

CHANNEL = "vcan0"
SCENARIO = "paper"
FORGED_RATE, FORGED_STEPS, FORGED_SPEED = 10.0, 60, 25.0  # Hz, samples, m/s
FORGE_FROM = 10  # sample from which the attacker answers
STALE_RATE, STALE_STEPS, STALE_AFTER, STALE_PAUSE = 50.0, 150, 40, 1.0  # Hz, -, sample, s
FLOOD_RATE, FLOOD_STEPS, FLOOD_AFTER, FLOOD_SECONDS = 10.0, 80, 10, 3.0  # Hz, -, sample, s
FLOOD_ID = 0x001
PLANT_TIMEOUT = 2.0  # s: the controller's --plant-timeout in kill_plant
KILL_PLANT_AFTER = 20  # commands seen before the plant is killed
KILL_STEPS, KILL_AT = 60, 20  # canloop run --faults kill@KILL_AT
REPLACE_STEPS, REPLACE_AT = 40, 20  # canloop run --faults replace@REPLACE_AT
COMMAND_ID, POSE_ID, BENCH_ID = 0x100, 0x110, 0x080  # dbc/canloop.dbc
COMMAND_AUTH_ID = 0x101
# Hz, samples: a period long enough for two cansend process starts in the guest (measured:
# see the check's "seconds"), so an attack pair is on the bus before the next real answer
SECOC_RATE, SECOC_STEPS = 1.0, 50
SECOC_KEY_HEX = "0f1e2d3c4b5a69788796a5b4c3d2e1f0"  # the bench's key (a test key, in a file)
ATTACKER_KEY_HEX = "00000000000000000000000000000001"  # a wrong key
CAPTURE_UNTIL = 18  # candump captures the authentic pairs of samples [0, 18): every counter
FORGE = (20, 30)  # heartbeats after which a forged pair goes out
REPLAY = (31, 41)  # heartbeats after which a captured pair goes out again
FINISH_AT = 44  # heartbeat after which a forged FINISHED goes out
FORGED_STEERING, FORGED_SECOC_SPEED = 0.3, 2.0  # rad, m/s: inside the plausibility limits


def bench_args(steps: int, out: Path, *extra: str) -> list[str]:
    """Authentication off unless ``extra`` turns it on (a later ``--auth`` wins): most checks
    attack the E2E, plausibility, flood and lifecycle rules; ``secoc`` attacks SecOC."""
    return ["--scenario", SCENARIO, "--law", "lyapunov", "--steps", str(steps), "--no-plots",
            "--interface", "socketcan", "--channel", CHANNEL, "--auth", "off", "-o", str(out),
            *extra]  # fmt: skip


def realtime(rate: float) -> list[str]:
    """Real time at ``rate`` samples per second (the paper scenario's Ts is 0.1 s)."""
    return ["--mode", "realtime", "--speedup", repr(rate * 0.1)]


def wait_for(bus: can.BusABC, accept: Callable[[can.Message], bool], count: int = 1) -> float:
    """Receive until ``count`` frames passed ``accept``; the wall time of the last one."""
    seen, deadline = 0, time.monotonic() + STARTUP_TIMEOUT
    while seen < count:
        msg = bus.recv(timeout=max(deadline - time.monotonic(), 0.01))
        if msg is None:
            raise RuntimeError(f"saw {seen} of {count} frames before the timeout")
        seen += accept(msg)
    return time.time()


def children(pid: int) -> list[int]:
    """Direct child processes of ``pid`` (from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def latest_heartbeat(bus: can.BusABC) -> int | None:
    """The sample index of the newest RUNNING heartbeat queued on ``bus`` (older ones are
    skipped: cansend is slower than a sample in the guest, an attacker must not fall behind)."""
    newest = None
    msg = bus.recv(timeout=0.2)
    while msg is not None:
        if msg.arbitration_id == BENCH_ID and msg.data[6] & 0x0F == 1:  # RunState RUNNING
            newest = int.from_bytes(bytes(msg.data[2:6]), "little")
        msg = bus.recv(timeout=0.0)
    return newest


def check_forged(work: Path) -> dict[str, object]:
    """The attacker listens and, for each heartbeat of sample k >= FORGE_FROM, cansends a
    ControlCommand with the counter of sample k + 1 (so it is on the bus before the real
    answer, whatever cansend's start-up costs) and a valid CRC, asking for FORGED_SPEED."""
    from can_bridge.codec import Codec, ControlMode
    from core.types import Command

    folder = work / "forged"
    codec = Codec()
    frames = {c: codec.encode_command(Command(0.0, FORGED_SPEED), ControlMode.TRACKING, c)
              for c in range(16)}  # fmt: skip
    stop = threading.Event()
    sent: list[int] = []
    with can.Bus(interface="socketcan", channel=CHANNEL,
                 can_filters=[{"can_id": BENCH_ID, "can_mask": 0x7FF}]) as bus:  # fmt: skip
        run = subprocess.Popen(canloop("run", *bench_args(FORGED_STEPS, folder),
                                       *realtime(FORGED_RATE)),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

        def attack() -> None:
            while not stop.is_set():
                k = latest_heartbeat(bus)
                if k is None or k < FORGE_FROM:
                    continue
                frame = frames[(k + 1) % 16]  # ahead of the real controller: next sample's
                subprocess.run(["cansend", CHANNEL,
                                f"{frame.arbitration_id:03X}#{bytes(frame.data).hex()}"],
                               check=False, timeout=10)  # fmt: skip
                sent.append(k)

        attacker = threading.Thread(target=attack, daemon=True)
        attacker.start()
        out, err = run.communicate(timeout=PROCESS_TIMEOUT)
        stop.set()
        attacker.join(5.0)
    return {**completed(run, out, err), "folder": str(folder), "forged_sent": len(sent)}


def check_stale(work: Path) -> dict[str, object]:
    folder = work / "stale"
    with can.Bus(interface="socketcan", channel=CHANNEL,
                 can_filters=[{"can_id": COMMAND_ID, "can_mask": 0x7FF}]) as bus:  # fmt: skip
        run = subprocess.Popen(canloop("run", *bench_args(STALE_STEPS, folder),
                                       *realtime(STALE_RATE)),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for(bus, lambda m: m.arbitration_id == COMMAND_ID, STALE_AFTER)
        (controller,) = children(run.pid)
        os.kill(controller, signal.SIGSTOP)
        stopped_at = time.time()
        time.sleep(STALE_PAUSE)
        os.kill(controller, signal.SIGCONT)
        out, err = run.communicate(timeout=PROCESS_TIMEOUT)
    return {**completed(run, out, err), "folder": str(folder), "stopped_at": stopped_at}


def check_flood(work: Path) -> dict[str, object]:
    folder = work / "flood"
    with can.Bus(interface="socketcan", channel=CHANNEL,
                 can_filters=[{"can_id": COMMAND_ID, "can_mask": 0x7FF}]) as bus:  # fmt: skip
        run = subprocess.Popen(canloop("run", *bench_args(FLOOD_STEPS, folder),
                                       *realtime(FLOOD_RATE)),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for(bus, lambda m: m.arbitration_id == COMMAND_ID, FLOOD_AFTER)
    flood_started = time.time()
    gen = subprocess.run(["nice", "-n", "19", "timeout", "-s", "INT", repr(FLOOD_SECONDS),
                          "cangen", CHANNEL,
                          "-I", f"{FLOOD_ID:X}", "-L", "8", "-D", "i", "-g", "0", "-i"],
                         capture_output=True, text=True, timeout=PROCESS_TIMEOUT)  # fmt: skip
    flood_ended = time.time()
    out, err = run.communicate(timeout=PROCESS_TIMEOUT)
    return {**completed(run, out, err), "folder": str(folder), "flood_started": flood_started,
            "flood_ended": flood_ended, "cangen_returncode": gen.returncode,
            "cangen_stderr": gen.stderr[-500:]}  # fmt: skip


def check_kill_plant(work: Path) -> dict[str, object]:
    folder = work / "kill-plant"
    with can.Bus(interface="socketcan", channel=CHANNEL,
                 can_filters=[{"can_id": COMMAND_ID, "can_mask": 0x7FF}]) as bus:  # fmt: skip
        controller = subprocess.Popen(canloop("controller", "--law", "lyapunov", "--interface",
                                              "socketcan", "--channel", CHANNEL, "--auth",
                                              "off", "--plant-timeout", repr(PLANT_TIMEOUT)),
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True)  # fmt: skip
        assert controller.stdout is not None
        if not controller.stdout.readline().startswith("ready"):
            raise RuntimeError(f"controller did not start: {controller.communicate()[1]}")
        plant = subprocess.Popen(canloop("plant", *bench_args(200, folder)),
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for(bus, lambda m: m.arbitration_id == COMMAND_ID, KILL_PLANT_AFTER)
        plant.kill()
        killed_at = time.monotonic()
        plant.wait()
        out, err = controller.communicate(timeout=PROCESS_TIMEOUT)
        exited_after = time.monotonic() - killed_at
    return {**completed(controller, out, err), "exited_after": exited_after,
            "plant_returncode": plant.returncode}  # fmt: skip


def check_kill_parent(work: Path) -> dict[str, object]:
    folder = work / "kill-parent"
    with can.Bus(interface="socketcan", channel=CHANNEL,
                 can_filters=[{"can_id": COMMAND_ID, "can_mask": 0x7FF}]) as bus:  # fmt: skip
        run = subprocess.Popen(canloop("run", *bench_args(2000, folder)),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for(bus, lambda m: m.arbitration_id == COMMAND_ID, 20)
        (controller,) = children(run.pid)
        run.kill()
        killed_at = time.monotonic()
        run.wait()
        deadline = killed_at + 30.0
        while alive(controller) and time.monotonic() < deadline:
            time.sleep(0.01)
        exited_after = time.monotonic() - killed_at
    return {"returncode": run.returncode, "controller_alive": alive(controller),
            "exited_after": exited_after}  # fmt: skip


def check_kill_controller(work: Path) -> dict[str, object]:
    folder = work / "kill-controller"
    run = subprocess.run(canloop("run", *bench_args(KILL_STEPS, folder, "--timeout", "0.2",
                                                    "--faults", f"kill@{KILL_AT}")),
                         capture_output=True, text=True, timeout=PROCESS_TIMEOUT)  # fmt: skip
    return {**completed(run, run.stdout, run.stderr), "folder": str(folder)}


def _cansend(*frames: can.Message | str) -> None:
    """One ``cansend`` per frame (a ``can.Message`` or cansend's ID#DATA), in order."""
    for frame in frames:
        text = frame if isinstance(frame, str) else (
            f"{frame.arbitration_id:03X}#{bytes(frame.data).hex()}")  # fmt: skip
        subprocess.run(["cansend", CHANNEL, text], check=True, timeout=30)


def _captured_pairs(candump_log: Path) -> dict[int, list[str]]:
    """Authentic (command, authenticator) pairs from ``candump -L``: by alive counter, the
    first pair with it (cansend syntax: ID#DATA)."""
    pairs: dict[int, list[str]] = {}
    command: str | None = None
    for line in candump_log.read_text().splitlines():
        frame = line.split()[2]  # "(time) vcan0 ID#DATA"
        frame_id, data = frame.split("#")
        if int(frame_id, 16) == COMMAND_ID:
            command = frame
        elif int(frame_id, 16) == COMMAND_AUTH_ID and command is not None:
            counter = int(data[2:4], 16) & 0x0F
            if int(command.split("#")[1][2:4], 16) & 0x0F == counter:
                pairs.setdefault(counter, [command, frame])
            command = None
    return pairs


def check_secoc(work: Path) -> dict[str, object]:
    """SecOC on vcan0 (module doc): forged, replayed and FINISHED attacks during one run."""
    from can_bridge.codec import Authenticator, Codec, ControlMode, RunState, SecOCKey
    from core.types import Command

    folder = work / "secoc"
    folder.mkdir(parents=True, exist_ok=True)
    key_file = work / "secoc.key"
    key_file.write_text(SECOC_KEY_HEX + "\n")
    attacker = Codec(authenticator=Authenticator(SecOCKey(bytes.fromhex(ATTACKER_KEY_HEX))))
    capture_log = work / "secoc-candump.log"
    sent: dict[str, list[list[float]]] = {"forged": [], "replayed": [], "finished": []}
    """Per attack: [heartbeat index, seconds its cansends took]."""
    captured: dict[int, list[str]] = {}
    stop = threading.Event()
    with can.Bus(interface="socketcan", channel=CHANNEL,
                 can_filters=[{"can_id": BENCH_ID, "can_mask": 0x7FF}]) as bus, \
            capture_log.open("w") as dump_out:  # fmt: skip
        dump = subprocess.Popen(["candump", "-L", f"{CHANNEL},{COMMAND_ID:X}:7FF,"
                                 f"{COMMAND_AUTH_ID:X}:7FF"], stdout=dump_out,
                                stderr=subprocess.PIPE, text=True)  # fmt: skip
        run = subprocess.Popen(canloop("run", *bench_args(SECOC_STEPS, folder, "--auth", "on",
                                                          "--key-file", str(key_file)),
                                       *realtime(SECOC_RATE)),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

        def attack() -> None:
            while not stop.is_set():
                k = latest_heartbeat(bus)
                if k is None:
                    continue
                ahead = (k + 1) % 16  # the next sample's counter: on the bus before the real one
                if k >= CAPTURE_UNTIL and dump.poll() is None:
                    dump.send_signal(signal.SIGINT)  # candump flushes its log and exits
                    dump.wait(10)
                    captured.update(_captured_pairs(capture_log))
                started = time.monotonic()
                if FORGE[0] <= k < FORGE[1]:
                    frame = attacker.encode_command(Command(FORGED_STEERING, FORGED_SECOC_SPEED),
                                                    ControlMode.TRACKING, ahead)  # fmt: skip
                    _cansend(frame, *attacker.secure(frame, k + 1))
                    sent["forged"].append([k, time.monotonic() - started])
                elif REPLAY[0] <= k < REPLAY[1] and ahead in captured:
                    _cansend(*captured[ahead])
                    sent["replayed"].append([k, time.monotonic() - started])
                elif k == FINISH_AT and not sent["finished"]:
                    frame = attacker.encode_bench_control(k + 1, RunState.FINISHED, 0.1)
                    _cansend(frame, *attacker.secure(frame, k + 1))
                    sent["finished"].append([k, time.monotonic() - started])

        worker = threading.Thread(target=attack, daemon=True)
        worker.start()
        out, err = run.communicate(timeout=PROCESS_TIMEOUT)
        stop.set()
        worker.join(30.0)
        if dump.poll() is None:
            dump.send_signal(signal.SIGINT)
            dump.wait(10)
    return {**completed(run, out, err), "folder": str(folder), "sent": sent,
            "captured": {str(c): pair for c, pair in captured.items()},
            "key_hex": SECOC_KEY_HEX}  # fmt: skip


def check_replace_controller(work: Path) -> dict[str, object]:
    folder = work / "replace-controller"
    key_file = work / "replace.key"
    key_file.write_text(SECOC_KEY_HEX + "\n")
    run = subprocess.run(canloop("run", *bench_args(REPLACE_STEPS, folder, "--auth", "on",
                                                    "--key-file", str(key_file),
                                                    "--faults", f"replace@{REPLACE_AT}")),
                         capture_output=True, text=True, timeout=PROCESS_TIMEOUT)  # fmt: skip
    return {**completed(run, run.stdout, run.stderr), "folder": str(folder)}


def check_filters() -> dict[str, object]:
    """The bench's kernel filters on vcan0: frames sent with cansend, seen by each socket."""
    from can_bridge.bus import open_foreign_bus, open_node_bus

    sockets = {"plant": open_node_bus("socketcan", CHANNEL, receives="PlantGateway"),
               "controller": open_node_bus("socketcan", CHANNEL, receives="Controller"),
               "bench": open_node_bus("socketcan", CHANNEL, receives="*"),
               "foreign": open_foreign_bus("socketcan", CHANNEL)}  # fmt: skip
    sent = ["100#0011223344556677", "110#0011223344556677", "001#00", "12345678#00",
            "300#00", "7FF#00"]  # fmt: skip
    try:
        for frame in sent:
            subprocess.run(["cansend", CHANNEL, frame], check=True, timeout=30)
        seen: dict[str, list[list[object]]] = {}
        for name, bus in sockets.items():
            seen[name] = []
            while (msg := bus.recv(timeout=1.0)) is not None:
                seen[name].append([msg.arbitration_id, msg.is_extended_id])
        dropped = {name: getattr(bus, "dropped_frames", None) for name, bus in sockets.items()}
    finally:
        for bus in sockets.values():
            bus.shutdown()
    return {"seen": seen, "dropped": dropped}


def main() -> int:
    work = Path(sys.argv[2])
    checks: dict[str, Check] = {
        "filters": check_filters,
        "forged": lambda: check_forged(work),
        "stale": lambda: check_stale(work),
        "flood": lambda: check_flood(work),
        "kill_plant": lambda: check_kill_plant(work),
        "kill_parent": lambda: check_kill_parent(work),
        "kill_controller": lambda: check_kill_controller(work),
        "replace_controller": lambda: check_replace_controller(work),
        "secoc": lambda: check_secoc(work),
    }
    only = set(os.environ.get("CANLOOP_FAULT_CHECKS", "").split(",")) - {""}
    return run_checks(checks, only)


if __name__ == "__main__":
    sys.exit(main())
