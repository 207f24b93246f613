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
- ``kill_controller``: ``canloop run --faults kill@K`` (the bench SIGKILLs its controller).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import can

CHANNEL = "vcan0"
SCENARIO = "paper"
PROCESS_TIMEOUT = 300.0  # s per bench process; generous for a loaded host
STARTUP_TIMEOUT = 120.0  # s for the first frame of a process that is still importing
FORGED_RATE, FORGED_STEPS, FORGED_SPEED = 10.0, 60, 25.0  # Hz, samples, m/s
FORGE_FROM = 10  # sample from which the attacker answers
STALE_RATE, STALE_STEPS, STALE_AFTER, STALE_PAUSE = 50.0, 150, 40, 1.0  # Hz, -, sample, s
FLOOD_RATE, FLOOD_STEPS, FLOOD_AFTER, FLOOD_SECONDS = 10.0, 80, 10, 3.0  # Hz, -, sample, s
FLOOD_ID = 0x001
PLANT_TIMEOUT = 2.0  # s: the controller's --plant-timeout in kill_plant
KILL_PLANT_AFTER = 20  # commands seen before the plant is killed
KILL_STEPS, KILL_AT = 60, 20  # canloop run --faults kill@KILL_AT
COMMAND_ID, POSE_ID, BENCH_ID = 0x100, 0x110, 0x080  # dbc/canloop.dbc


def canloop(*args: str) -> list[str]:
    return [sys.executable, "-m", "canloop", *args]


def bench_args(steps: int, out: Path, *extra: str) -> list[str]:
    """Authentication off: these checks attack the E2E, plausibility, flood and lifecycle rules
    with can-utils (SecOC's own rejection of forged and replayed frames: tests/test_secoc.py,
    tests/test_bench_auth.py and the fault table's [auth on] rows)."""
    return ["--scenario", SCENARIO, "--law", "lyapunov", "--steps", str(steps), "--no-plots",
            "--interface", "socketcan", "--channel", CHANNEL, "--auth", "off", "-o", str(out),
            *extra]  # fmt: skip


def realtime(rate: float) -> list[str]:
    """Real time at ``rate`` samples per second (the paper scenario's Ts is 0.1 s)."""
    return ["--mode", "realtime", "--speedup", repr(rate * 0.1)]


def completed(proc: subprocess.Popen[str] | subprocess.CompletedProcess[str], out: str,
              err: str) -> dict[str, object]:  # fmt: skip
    return {"returncode": proc.returncode, "stdout": out, "stderr": err}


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
                msg = bus.recv(timeout=0.2)
                if msg is None or msg.data[6] & 0x0F != 1:  # RunState RUNNING only
                    continue
                k = int.from_bytes(bytes(msg.data[2:6]), "little")
                if k < FORGE_FROM:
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
    result_path, work = Path(sys.argv[1]), Path(sys.argv[2])
    os.environ["PYTHONUNBUFFERED"] = "1"
    checks: dict[str, Callable[[], dict[str, object]]] = {
        "filters": check_filters,
        "forged": lambda: check_forged(work),
        "stale": lambda: check_stale(work),
        "flood": lambda: check_flood(work),
        "kill_plant": lambda: check_kill_plant(work),
        "kill_parent": lambda: check_kill_parent(work),
        "kill_controller": lambda: check_kill_controller(work),
    }
    only = set(os.environ.get("CANLOOP_FAULT_CHECKS", "").split(",")) - {""}
    results: dict[str, object] = {}
    for name, check in checks.items():
        if only and name not in only:
            continue
        started = time.monotonic()
        try:
            results[name] = check()
        except Exception as error:  # recorded, then asserted on by the host-side test
            results[name] = {"error": f"{type(error).__name__}: {error}"}
        results[name]["guest_seconds"] = time.monotonic() - started  # type: ignore[index]
    result_path.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
