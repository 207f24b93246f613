"""The multi-process CAN bench on a real SocketCAN vcan0, run INSIDE one UML guest by
tests/test_bench_uml.py; writes one JSON result file, leaves the run folders in WORK_DIR.

Usage (in the guest):  python tests/uml_bench_checks.py RESULT.json WORK_DIR

Checks (each records what it saw; the host-side tests assert on it):

- ``lockstep_<law>``: ``canloop run --interface socketcan --channel vcan0`` (plant here, the
  controller a separate ``canloop controller`` process) with ``candump -L vcan0`` capturing the
  bus, plus the two in-process baselines of the same scenario/seed/law in this guest: the
  virtual-bus bench (``run_bench`` on ``virtual``) and ``run_closed_loop(quantize=True)``;
- ``canplayer``: ``canplayer -I bus.log`` replays the smc run's log onto vcan0 at its recorded
  timing; a python-can receiver takes every frame (decoded afterwards through the bench's
  codec: CRC, counter, range; decoding inside the receive loop made it fall behind the player
  and the socket drop frames);
- ``realtime_100``, ``realtime_10``: ``canloop run --mode realtime --speedup R Ts`` over vcan0;
- ``plant_watchdog``: ``canloop plant`` against an external ``canloop controller`` that is
  SIGKILLed after KILL_AFTER commands;
- ``controller_watchdog``: a ``canloop controller`` process is fed FED_SAMPLES input samples
  from this script, then nothing: its safe-stop commands are observed on the bus, then it is
  ended with SIGTERM.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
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
#: candump's socket receive buffer [bytes] (-r, as root past rmem_max): a loaded guest that
#: schedules candump late must not drop frames of the run it captures.
CANDUMP_BUFFER = 16 * 1024 * 1024
SCENARIO = "paper"
SCENARIO_TS = 0.1  # s: the Ts of SCENARIO
LAWS = ("lyapunov", "smc")
STEPS = 100  # samples per lockstep run (10 s of the paper's circuit)
#: Real-time runs: rate [Hz] -> samples. At 100 Hz the controller's input watchdog is
#: 3 periods = 30 ms, shorter than the guest's scheduling stalls (up to ~60 ms seen), so a
#: safe stop may happen there; at 10 Hz (300 ms) it must not.
REALTIME_RUNS = {100.0: 200, 10.0: 30}
WATCHDOG_STEPS = 120  # the stop comes at ~33; 3 m/s -> 0 takes ~10 samples; the rest is
# slack for the observer, which must see 30 commands and kill before the plant is done
KILL_AFTER = 30  # commands seen on the bus before the controller is killed
FED_SAMPLES = 5  # input samples given to the controller before its inputs go silent
FED_SPEED = 2.0  # m/s, reference: a straight line along +x
FED_LATERAL_OFFSET = 0.1  # m, so that the law commands a non-zero steering angle
WATCHDOG_TIMEOUT = 0.05  # s, lockstep wait per sample once the controller is gone
SAFE_STOP_FRAMES = 3  # controller safe-stop commands to observe before ending it
COMMAND_ID = 0x100  # ControlCommand (dbc/canloop.dbc)
SO_RCVBUFFORCE = getattr(socket, "SO_RCVBUFFORCE", 33)
RECEIVE_BUFFER = 16 * 1024 * 1024  # bytes: every frame of a replayed log
BIND_TIMEOUT = 10.0  # s for candump to bind its socket
QUIET_TIMEOUT = 5.0  # s without a frame that ends a receive loop


def bench_args(law: str, steps: int, out: Path) -> list[str]:
    return ["--scenario", SCENARIO, "--law", law, "--steps", str(steps), "--no-plots",
            "--interface", "socketcan", "--channel", CHANNEL, "--auth", "off",
            "-o", str(out)]  # fmt: skip


def raw_receivers() -> int:
    """CAN_RAW receivers registered on CHANNEL (/proc/net/can/rcvlist_all)."""
    text = Path("/proc/net/can/rcvlist_all").read_text()
    return sum(1 for line in text.splitlines() if line.strip().startswith(CHANNEL))


def baselines(law: str, folder: Path) -> None:
    """The in-process references of one law in this guest: virtual-bus bench and sim."""
    from canloop.bench import BenchOptions, run_bench
    from canloop.report import write_run
    from canloop.scenarios import load_scenario
    from canloop.sim import run_closed_loop

    scenario = load_scenario(SCENARIO)
    virtual = run_bench(scenario, law, BenchOptions(log_path=folder / "virtual" / "bus.log"),
                        steps=STEPS)  # fmt: skip
    write_run(folder / "virtual", virtual.run, plots=False)
    sim = run_closed_loop(scenario, law, quantize=True, steps=STEPS)
    write_run(folder / "sim", sim, plots=False)


def check_lockstep(law: str, work: Path) -> dict[str, object]:
    folder = work / f"lockstep-{law}"
    baselines(law, folder)
    dump_path = folder / "candump.log"
    expected_frames = STEPS * 11 + 1  # 11 frames per sample + the FINISHED heartbeat
    baseline_receivers = raw_receivers()
    with dump_path.open("w") as dump_log:
        dump = subprocess.Popen(["candump", "-r", str(CANDUMP_BUFFER), "-L", "-n",
                                 str(expected_frames), CHANNEL],
                                stdout=dump_log, stderr=subprocess.PIPE, text=True)  # fmt: skip
        deadline = time.monotonic() + BIND_TIMEOUT
        while raw_receivers() == baseline_receivers and time.monotonic() < deadline:
            time.sleep(0.01)
        run = subprocess.run(canloop("run", *bench_args(law, STEPS, folder / "can")),
                             capture_output=True, text=True, timeout=PROCESS_TIMEOUT)  # fmt: skip
        try:  # candump -n exits by itself once it has every frame
            dump.wait(timeout=QUIET_TIMEOUT)
            dump_complete = True
        except subprocess.TimeoutExpired:
            dump_complete = False
            dump.send_signal(signal.SIGINT)
            dump.wait(timeout=QUIET_TIMEOUT)
    return {**completed(run, run.stdout, run.stderr), "folder": str(folder),
            "candump_returncode": dump.returncode,
            "candump_exited_by_itself": dump_complete}  # fmt: skip


AUTH_STEPS = 30
AUTH_KEY_HEX = "000102030405060708090a0b0c0d0e0f"


def check_lockstep_auth(work: Path) -> dict[str, object]:
    """`canloop run` over vcan0 with the default authentication (on for socketcan), the key
    from the environment; the controller process gets it from the bench."""
    folder = work / "lockstep-auth"
    args = [a for a in bench_args("lyapunov", AUTH_STEPS, folder) if a not in ("--auth", "off")]
    env = {**os.environ, "CANLOOP_SECOC_KEY": AUTH_KEY_HEX}
    run = subprocess.run(canloop("run", *args), capture_output=True, text=True, env=env,
                         timeout=PROCESS_TIMEOUT)  # fmt: skip
    return {**completed(run, run.stdout, run.stderr), "folder": str(folder)}


def check_canplayer(work: Path) -> dict[str, object]:
    """Replay the smc run's bench log; decode every received frame with a fresh codec."""
    from can_bridge.codec import Codec, Rejection

    log_path = work / "lockstep-smc" / "can" / "bus.log"
    expected = sum(1 for _ in can.LogReader(log_path))
    messages: list[can.Message] = []
    with can.Bus(interface="socketcan", channel=CHANNEL) as receiver:
        # The whole log fits the socket's queue: a receiver the loaded guest schedules late
        # catches up instead of losing frames (as root, SO_RCVBUFFORCE passes rmem_max).
        receiver.socket.setsockopt(socket.SOL_SOCKET, SO_RCVBUFFORCE, RECEIVE_BUFFER)
        player = subprocess.Popen(["canplayer", "-I", str(log_path)], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True)  # fmt: skip
        while len(messages) < expected:
            msg = receiver.recv(timeout=QUIET_TIMEOUT)
            if msg is None:
                break
            messages.append(msg)
        out, err = player.communicate(timeout=PROCESS_TIMEOUT)
    codec = Codec()  # decoded afterwards: the receive loop must keep up with the player
    received = [[m.arbitration_id, bytes(m.data).hex(), isinstance(codec.decode(m), Rejection)]
                for m in messages]  # fmt: skip
    return {**completed(player, out, err), "log": str(log_path), "received": received,
            "rejections": codec.rejections.as_dict()}  # fmt: skip


def check_realtime(work: Path, rate: float) -> dict[str, object]:
    folder = work / f"realtime-{rate:g}"
    speedup = rate * SCENARIO_TS  # samples per second -> times faster than real time
    run = subprocess.run(canloop("run", *bench_args("smc", REALTIME_RUNS[rate], folder), "--mode",
                                 "realtime", "--speedup", repr(speedup)),
                         capture_output=True, text=True, timeout=PROCESS_TIMEOUT)  # fmt: skip
    return {**completed(run, run.stdout, run.stderr), "folder": str(folder)}


def start_controller(law: str) -> subprocess.Popen[str]:
    proc = subprocess.Popen(canloop("controller", "--law", law, "--interface", "socketcan",
                                    "--channel", CHANNEL, "--auth", "off"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    assert proc.stdout is not None
    line = proc.stdout.readline()  # blocks until "ready" or the process dies
    if not line.startswith("ready"):
        proc.kill()
        raise RuntimeError(f"controller did not start: {line!r} {proc.communicate()[1]!r}")
    return proc


def count_frames(bus: can.BusABC, count: int, accept: Callable[[can.Message], bool]) -> int:
    """Receive until ``count`` frames passed ``accept`` (or the bus went quiet after the
    first frame, which may take a process start-up); the count seen."""
    seen = 0
    timeout = STARTUP_TIMEOUT
    while seen < count:
        msg = bus.recv(timeout=timeout)
        if msg is None:
            break
        timeout = QUIET_TIMEOUT
        seen += accept(msg)
    return seen


def check_plant_watchdog(work: Path) -> dict[str, object]:
    """SIGKILL the controller process mid-run: the plant must report its safe stop."""
    folder = work / "plant-watchdog"
    with can.Bus(interface="socketcan", channel=CHANNEL) as observer:
        controller = start_controller("lyapunov")
        argv = canloop("plant", *bench_args("lyapunov", WATCHDOG_STEPS, folder), "--timeout",
                       repr(WATCHDOG_TIMEOUT))  # fmt: skip
        plant = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        seen = count_frames(observer, KILL_AFTER, lambda m: m.arbitration_id == COMMAND_ID)
        controller.kill()
        controller.wait()
        out, err = plant.communicate(timeout=PROCESS_TIMEOUT)
    return {**completed(plant, out, err), "folder": str(folder), "commands_before_kill": seen,
            "controller_returncode": controller.returncode}  # fmt: skip


def check_controller_watchdog() -> dict[str, object]:
    """Feed a controller process FED_SAMPLES samples, then go silent: it must command safe
    stops (speed 0, steering held), then end on SIGTERM with its report."""
    from can_bridge.codec import Codec, CommandSample, ControlMode, Decoded, RunState
    from core.types import ReferenceSample, VehiclePose

    feeder, listener = Codec(), Codec()
    commands: list[dict[str, float]] = []

    def is_command(msg: can.Message) -> bool:
        if msg.arbitration_id != COMMAND_ID:
            return False
        decoded = listener.decode_stateless(msg)
        if not isinstance(decoded, Decoded):
            return False
        value = listener.sample_value(listener.kind_of(decoded.message_name),
                                      {decoded.message_name: decoded.signals})  # fmt: skip
        assert isinstance(value, CommandSample)
        commands.append({"counter": decoded.counter, "mode": int(value.mode),
                         "speed": value.command.speed,
                         "steering_angle": value.command.steering_angle})  # fmt: skip
        return True

    with can.Bus(interface="socketcan", channel=CHANNEL) as bus:
        controller = start_controller("lyapunov")
        for k in range(FED_SAMPLES):
            t = 0.1 * k
            reference = ReferenceSample(FED_SPEED * t, 0.0, 0.0, FED_SPEED, 0.0, t=t)
            pose = VehiclePose(FED_SPEED * t, FED_LATERAL_OFFSET, 0.0, FED_SPEED)
            for frame in (feeder.encode_bench_control(k, RunState.RUNNING, 0.1),
                          *feeder.encode_pose(pose, k % 16),
                          *feeder.encode_reference(reference, k % 16)):  # fmt: skip
                bus.send(frame)
            count_frames(bus, 1, is_command)  # lockstep: the answer before the next sample
        count_frames(bus, SAFE_STOP_FRAMES, is_command)  # then only the watchdog speaks
        controller.send_signal(signal.SIGTERM)
        out, err = controller.communicate(timeout=PROCESS_TIMEOUT)
    return {**completed(controller, out, err), "commands": commands,
            "safe_stop_mode": int(ControlMode.SAFE_STOP)}  # fmt: skip


def main() -> int:
    work = Path(sys.argv[2])
    checks: dict[str, Check] = {
        **{f"lockstep_{law}": (lambda law=law: check_lockstep(law, work)) for law in LAWS},
        "canplayer": lambda: check_canplayer(work),
        "lockstep_auth": lambda: check_lockstep_auth(work),
        **{f"realtime_{rate:g}": (lambda rate=rate: check_realtime(work, rate))
           for rate in REALTIME_RUNS},
        "plant_watchdog": lambda: check_plant_watchdog(work),
        "controller_watchdog": check_controller_watchdog,
    }
    return run_checks(checks)


if __name__ == "__main__":
    sys.exit(main())
