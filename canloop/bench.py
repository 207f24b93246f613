"""The closed loop over CAN: plant gateway + controller node + recorder on one bus.

Two timing modes:

- ``lockstep`` (deterministic): the plant publishes sample k and waits (up to ``timeout``) for
  the command and diagnostics of sample k before stepping. Frames carry simulated time.
- ``realtime``: the plant publishes at wall-clock instants t0 + k * period and uses the latest
  valid command; loop-period jitter and pose->command latency are measured.

The controller runs in this process (a second bus on the same ``virtual`` channel; the
embedded default) or as a separate ``canloop controller`` process (any other interface, e.g.
``socketcan`` on vcan0). Every frame on the bus is recorded to a log that is complete and
closed on normal end, errors, SIGINT and SIGTERM.

Flood protection: each node's bus passes only the ids the DBC lists it as receiver of (kernel
filters on SocketCAN); the recorder drains at most ``RECORD_BUDGET`` of a period per sample in
real time; frames lost to full receive queues are counted (``dropped_frames``). End status
(``run_status``): ``completed`` only if no safe stop, no controller loss and no controller
replacement (``can_bridge/session.py``) happened; else ``faulted`` with the reasons (exit code
3 in the CLI). A real-time loop stall beyond its bound
is a ``warning`` (reported, not a fault: the plant does not advance while it stalls).
"""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import can
import numpy as np

from can_bridge.bus import (
    bus_options,
    dropped_frames,
    open_foreign_bus,
    open_node_bus,
    resolve_bus_config,
)
from can_bridge.codec import Authenticator, Codec, RunState, SecOCKey
from can_bridge.codec.secoc import KEY_ENV
from can_bridge.controller_node import ControllerNode, ControllerNodeStats
from can_bridge.faults import FaultSpec, FaultyBus
from can_bridge.gateway import GatewayStats, PlantGateway
from can_bridge.plausibility import PlausibilityCheck, ResolvedLimits
from can_bridge.recorder import BusRecorder, SplitRecorder
from canloop.options import STARTUP_TIMEOUT, resolve_auth
from canloop.sim import (
    PlantLike,
    RunResult,
    close_plant,
    fmu_plant_factory,
    plant_parameters,
    raise_if_failed,
    recorded_columns,
    resolve_controller,
    sample_count,
    solver_meta,
    wheelbase_of,
)
from core.errors import CanloopError
from core.interrupts import check_interrupt, interruptible, shielded
from core.metrics import compute_metrics
from core.runlog import SignalLog
from core.scenario import Scenario
from fmu.variables import BY_NAME

Mode = Literal["lockstep", "realtime"]
#: Share of a real-time period the recorder may spend draining (the rest waits, bounded).
RECORD_BUDGET = 0.25
#: Exit code of a run that ended faulted (safe stop, controller lost).
FAULTED_EXIT = 3


@dataclass(frozen=True)
class BenchOptions:
    """How the loop runs. ``period`` (real time) defaults to the scenario's Ts."""

    mode: Mode = "lockstep"
    interface: str | None = None
    channel: str | None = None
    log_path: Path = Path("bus.log")
    timeout: float = 1.0
    period: float | None = None
    separate_process: bool | None = None
    spawn_controller: bool = True
    stale_samples: int = 3
    startup_timeout: float = STARTUP_TIMEOUT
    auth: Literal["on", "off"] | None = None
    """SecOC authentication of ControlCommand and BenchControl (docs/can.md); None: on for
    every interface but ``virtual`` (whose recorded golden logs carry no authenticator)."""
    key_file: Path | None = None
    """The key (32 hex digits) if on; None: the environment variable CANLOOP_SECOC_KEY."""
    key: SecOCKey | None = None
    """A key object (Python API); given, it wins over ``auth``/``key_file``."""
    on_sample: Callable[[int], None] | None = None
    """Called after each sample (a progress bar)."""
    bitrate: int | None = None
    fd: bool = False
    faults: tuple[FaultSpec, ...] = ()


@dataclass
class BenchResult:
    run: RunResult
    log_path: Path
    frames_logged: int
    interface: str
    channel: str
    gateway: GatewayStats
    controller: ControllerNodeStats | None
    plant_rejections: dict[str, int]
    controller_rejections: dict[str, int] | None
    timing: dict[str, float] = field(default_factory=dict)
    auth: str = "off"
    """"on" (SecOC key given) or "off"."""
    status: str = "completed"
    end_reasons: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    dropped: dict[str, int | None] = field(default_factory=dict)
    plausibility: dict[str, object] = field(default_factory=dict)
    faults: dict[str, object] = field(default_factory=dict)
    sessions: dict[str, object] = field(default_factory=dict)
    """Controller identities the plant saw (``SessionReport.as_dict``)."""
    controller_process: dict[str, object] = field(default_factory=dict)
    """A separate controller process's final report (its last stdout line), if it gave one."""

    def summary(self) -> dict[str, object]:
        g = self.gateway
        out: dict[str, object] = {
            "status": self.status,
            "end_reasons": self.end_reasons,
            "warnings": self.warnings,
            "dropped_frames": self.dropped,
            "plausibility": self.plausibility,
            "implausible_commands": g.implausible_commands,
            "faults": self.faults,
            "interface": self.interface,
            "channel": self.channel,
            "bus_log": str(self.log_path),
            "frames_logged": self.frames_logged,
            "samples": g.samples,
            "missed_commands": g.missed_commands,
            "untied_commands": g.untied_commands,
            "plant_safe_stop_at": g.safe_stop_at,
            "plant_safe_stop_reason": g.safe_stop_reason,
            "controller_safe_stop_commands": g.controller_safe_stops,
            "controller_sessions": self.sessions,
            "auth": self.auth,
            "plant_rejections": self.plant_rejections,
            "plant_listener_errors": g.listener_errors,
            "timing": self.timing,
        }
        if self.controller is not None:
            out["controller_samples"] = self.controller.samples
            out["controller_watchdog_stops"] = self.controller.safe_stop_commands
            out["controller_rejections"] = self.controller_rejections
            out["controller_listener_errors"] = self.controller.listener_errors
            out["controller_exit_reason"] = self.controller.exit_reason
        elif self.controller_process:
            out["controller_samples"] = self.controller_process.get("samples")
            out["controller_watchdog_stops"] = self.controller_process.get("watchdog_stops")
            out["controller_rejections"] = self.controller_rejections
            out["controller_listener_errors"] = self.controller_process.get("listener_errors")
            out["controller_exit_reason"] = self.controller_process.get("exit_reason")
        return out


def drain(
    bus: can.BusABC, listener: can.Listener, timeout: float = 0.0, budget: float | None = None
) -> int:
    """Deliver every waiting frame to ``listener`` (errors go to its ``on_error``); with
    ``budget``, stop after that many seconds even if frames keep coming (a flood)."""
    count = 0
    deadline = None if budget is None else time.perf_counter() + budget
    msg = bus.recv(timeout)
    while msg is not None:
        try:
            listener.on_message_received(msg)
        except Exception as error:  # a raising listener must not stop the loop
            listener.on_error(error)
        count += 1
        if deadline is not None and time.perf_counter() > deadline:
            break
        msg = bus.recv(0.0)
    return count


def serve(
    bus: can.BusABC,
    node: ControllerNode,
    stop: threading.Event | None = None,
    clock: Callable[[], float] = time.monotonic,
    parent_alive: Callable[[], bool] | None = None,
) -> None:
    """Controller-side loop: receive, run the law, watch the inputs; ends on FINISHED, on
    plant loss (``node.stats.exit_reason``) or when ``parent_alive()`` turns False."""
    poll = node.ts / 4.0
    while not node.stats.finished and not (stop is not None and stop.is_set()):
        if threading.current_thread() is threading.main_thread():
            check_interrupt()
        drain(bus, node, poll, budget=poll)
        node.check_inputs(clock())
        if node.stats.exit_reason:
            return
        if parent_alive is not None and not parent_alive():
            node.stats.exit_reason = "plant lost: its parent process is gone"
            return


def percentiles_ms(values: list[float]) -> dict[str, float]:
    if not values:
        return {"p50_ms": float("nan"), "p99_ms": float("nan"), "max_ms": float("nan")}
    a = np.asarray(values) * 1e3
    return {"p50_ms": float(np.percentile(a, 50)), "p99_ms": float(np.percentile(a, 99)),
            "max_ms": float(np.max(a))}  # fmt: skip


def _controller_argv(
    law: str, interface: str, channel: str, ts: float, wheelbase: float,
    gains: Mapping[str, float], options: Mapping[str, object], stale_after: float,
    faults: tuple[FaultSpec, ...] = (),
) -> list[str]:  # fmt: skip
    argv = [sys.executable, "-m", "canloop", "controller", "--law", law,
            "--interface", interface, "--channel", channel, "--ts", repr(ts),
            "--wheelbase", repr(wheelbase), "--stale-after", repr(stale_after),
            "--plant-timeout", repr(max(5.0, 3.0 * stale_after)),
            "--parent-pid", str(os.getpid())]  # fmt: skip
    if faults:
        argv += ["--faults", ";".join(spec.text() for spec in faults)]
    for name, value in gains.items():
        argv += ["--gain", f"{name}={value!r}"]
    for name, value in options.items():
        argv += ["--option", f"{name}={value}"]
    return argv


def _start_controller_process(argv: list[str], timeout: float,
                              key: SecOCKey | None = None) -> subprocess.Popen[str]:  # fmt: skip
    """Start ``canloop controller``; the SecOC key goes through its environment, never argv."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    if key is not None:
        env[KEY_ENV] = key.value.hex()
    argv = [*argv, "--auth", "off" if key is None else "on"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)  # fmt: skip
    assert proc.stdout is not None
    ready: list[str] = []
    reader = threading.Thread(target=lambda: ready.append(proc.stdout.readline()), daemon=True)
    reader.start()
    with interruptible():  # a long wait: a second Ctrl-C ends it at once
        reader.join(timeout)
    if not ready or not ready[0].startswith("ready"):
        still_starting = not ready and proc.poll() is None
        proc.kill()
        _, err = proc.communicate(timeout=5)
        if still_starting:
            raise CanloopError(f"controller process did not start within {timeout:g} s "
                               "(--startup-timeout)")  # fmt: skip
        last = (err or "").strip().splitlines()[-1:] or ["no output"]
        raise CanloopError(f"controller process did not start: {last[0]}")
    return proc


def run_bench(
    scenario: Scenario,
    law: str,
    bench: BenchOptions,
    *,
    gains: Mapping[str, float] | None = None,
    options: Mapping[str, object] | None = None,
    plant_overrides: Mapping[str, float | int | bool] | None = None,
    fmi_version: int = 2,
    steps: int | None = None,
    plant_factory: Callable[[dict[str, float | int | bool]], PlantLike] | None = None,
) -> BenchResult:
    """Run ``law`` on ``scenario`` over CAN; an interrupt ends it early, keeping all data."""
    reference = scenario.build_reference()
    ts = scenario.ts
    n = sample_count(scenario, steps)
    params = plant_parameters(scenario, plant_overrides)
    controller, merged_gains, merged_options = resolve_controller(
        scenario, law, gains, options, params
    )
    interface, channel = resolve_bus_config(bench.interface, bench.channel)
    key = bench.key if bench.key is not None else resolve_auth(
        bench.auth, bench.key_file, default_on=interface != "virtual")  # fmt: skip

    def node_codec() -> Codec:
        """Each node its own codec: keyed (own freshness state) if authentication is on."""
        return Codec(authenticator=None if key is None else Authenticator(key))
    bus_options(interface, bench.bitrate, bench.fd)  # a bad --bitrate fails before the plant
    # The controller's input watchdog, in wall-clock seconds: stale_samples periods in real
    # time; in lockstep the plant may take up to its own timeout per sample.
    period = bench.period or ts
    stale_after = bench.stale_samples * (period if bench.mode == "realtime"
                                         else max(period, bench.timeout))  # fmt: skip
    separate = bench.separate_process
    if separate is None:
        separate = interface != "virtual"
    if separate and interface == "virtual":
        raise CanloopError("the virtual interface is in-process only: no separate controller")
    if separate and not bench.spawn_controller and any(f.side == "controller"
                                                       for f in bench.faults):  # fmt: skip
        raise CanloopError("--faults: an external controller's frames cannot be faulted here; "
                           "use side=plant, or give the controller process --faults")
    if plant_factory is None:
        plant_factory = fmu_plant_factory(fmi_version)
    log = SignalLog(n)
    limits = ResolvedLimits.resolve(
        scenario.plausibility,
        steering_max=float(params.get("steering_max", BY_NAME["steering_max"].start)),
        speed_max=float(np.max(np.abs(reference.speed))) if len(reference.speed) else 0.0,
    )
    codec_ids = Codec()
    command_id = codec_ids.message("ControlCommand").frame_id
    controller_faults = tuple(f for f in bench.faults if f.side == "controller")
    plant_faults = tuple(f for f in bench.faults if f.side == "plant")
    kill_at = min((f.start for f in controller_faults if f.kind == "kill"), default=None)
    replace_at = frozenset(f.start for f in controller_faults if f.kind == "replace")
    wrappers: dict[str, FaultyBus] = {}
    buses: list[can.BusABC] = []
    proc: subprocess.Popen[str] | None = None
    node: ControllerNode | None = None
    ctrl_bus: can.BusABC | None = None
    stop = threading.Event()
    worker: threading.Thread | None = None
    timing: dict[str, float] = {}
    completed = False
    failure: Exception | None = None
    controller_died: list[str] = []
    ctrl_inner: can.BusABC | None = None
    respawn: list[str] = []
    process_report: dict[str, object] = {}
    plant = plant_factory(params)
    try:
        plant_bus = open_node_bus(interface, channel, receives="PlantGateway",
                                  bitrate=bench.bitrate, fd=bench.fd)
        buses.append(plant_bus)
        record_bus = open_foreign_bus(interface, channel, bench.bitrate, bench.fd)
        buses.append(record_bus)
        record_bench_bus = open_node_bus(interface, channel, receives="*")
        buses.append(record_bench_bus)
        if plant_faults:
            plant_bus = wrappers["plant"] = FaultyBus(
                plant_bus, list(plant_faults), codec=codec_ids,
                default_ids=(codec_ids.message("VehiclePose").frame_id,),
                cycle_id=codec_ids.message("BenchControl").frame_id)  # fmt: skip
        if separate and bench.spawn_controller:
            passed = tuple(f for f in controller_faults if f.kind not in ("kill", "replace"))
            argv = _controller_argv(law, interface, channel, ts, wheelbase_of(params),
                                    merged_gains, merged_options, stale_after,
                                    passed)  # fmt: skip
            argv += ["--bitrate", str(bench.bitrate)] if bench.bitrate else []
            argv += ["--fd"] if bench.fd else []
            proc = _start_controller_process(argv, bench.startup_timeout, key)
            respawn = argv
        elif not separate:
            ctrl_bus = ctrl_inner = open_node_bus(interface, channel, receives="Controller",
                                                  bitrate=bench.bitrate, fd=bench.fd)
            buses.append(ctrl_bus)
            if controller_faults:
                ctrl_bus = wrappers["controller"] = FaultyBus(
                    ctrl_bus, list(controller_faults), codec=codec_ids,
                    default_ids=(command_id,), cycle_id=command_id)  # fmt: skip
            realtime = bench.mode == "realtime"
            node = ControllerNode(controller, ctrl_bus.send, ts, codec=node_codec(),
                                  stale_after=stale_after,
                                  clock=time.perf_counter if realtime else None)  # fmt: skip
            if realtime:
                worker = threading.Thread(target=serve, daemon=True,
                                          args=(ctrl_bus, node, stop, time.perf_counter))
                worker.start()
        gateway = PlantGateway(plant, reference, ts, plant_bus.send, log, codec=node_codec(),
                               stale_samples=bench.stale_samples, period=period,
                               plausibility=PlausibilityCheck(limits, ts))  # fmt: skip

        def before_sample(k: int) -> None:
            """Kill and replace faults; notice a controller process that died."""
            nonlocal proc
            if k in replace_at and node is not None:
                node.request_restart()  # a fresh instance answers sample k
            if proc is None:
                return
            if k in replace_at and respawn and proc.poll() is None:
                proc.kill()
                proc.wait()
                proc = _start_controller_process(respawn, bench.startup_timeout, key)
            if kill_at is not None and k == kill_at and proc.poll() is None:
                proc.kill()
                proc.wait()
            if not controller_died and proc.poll() is not None:
                controller_died.append(f"controller process exited with code "
                                       f"{proc.returncode} before sample {k}")  # fmt: skip

        bench_ids = frozenset(m.frame_id for m in codec_ids.db.messages)
        with SplitRecorder(bench.log_path, record_bus, record_bench_bus, bench_ids) as recorder:
            try:
                with interruptible():
                    timing = _run_loop(bench, gateway, plant_bus, node, ctrl_bus, recorder, n,
                                       ts, separate, period, before_sample)
                completed = True
            except KeyboardInterrupt:
                completed = False  # keep everything recorded so far
            except Exception as error:  # also kept: the partial run goes to the run folder
                failure = error
            finally:
                with shielded():  # the end of the run: no signal may cut it short
                    # the end frame carries the time of the sample it names (its counter):
                    # the planned end only when every sample ran
                    end = gateway.stats.samples * ts if bench.mode == "lockstep" else time.time()
                    gateway.finish(end, RunState.FINISHED if completed else RunState.ABORTED)
                    if node is not None and ctrl_bus is not None and worker is None:
                        drain(ctrl_bus, node)
                    stop.set()
                    if worker is not None:
                        worker.join(2.0)
                    if proc is not None:
                        if not controller_died and proc.poll() is not None:
                            controller_died.append(f"controller process exited with code "
                                                   f"{proc.returncode} during the run")  # fmt: skip
                        _stop_controller_process(proc)
                        process_report = _process_report(proc)
                    if interface != "virtual":
                        recorder.settle()
    finally:
        with shielded():
            stop.set()
            if proc is not None and proc.poll() is None:
                proc.kill()
            for wrapper in wrappers.values():
                wrapper.shutdown()  # and the bus it wraps
            for bus in buses:
                bus.shutdown()
            close_plant(plant)
    columns = recorded_columns(log, failure)
    reasons = end_reasons(gateway.stats, node.stats if node else None, controller_died, timing)
    status = run_status(completed, failure, reasons)
    warnings = run_warnings(timing)
    dropped = {**recorder.dropped_frames(), "plant": dropped_frames(buses[0])}
    if node is not None and ctrl_inner is not None:
        dropped["controller"] = dropped_frames(ctrl_inner)
    plausibility = {"limits": limits.as_dict(), "rejected": gateway.plausibility.as_dict()}  # type: ignore[union-attr]
    plant_rejections = gateway.codec.rejections.as_dict()
    controller_rejections = node.codec.rejections.as_dict() if node else (
        process_report.get("rejections"))  # type: ignore[assignment]  # fmt: skip
    faults = {"specs": [f.text() for f in bench.faults],
              "injected": {side: dict(w.counts) for side, w in wrappers.items()}}  # fmt: skip
    run = RunResult(
        scenario=scenario, law=law, gains=merged_gains, options=dict(merged_options),
        plant_parameters=params, quantized=True, columns=columns,
        metrics=compute_metrics(columns, ts), completed=status == "completed",
        meta={"samples_planned": n, "ts": ts, "fmi_version": fmi_version, "transport": "can",
              "mode": bench.mode, "status": status, "end_reasons": reasons, "warnings": warnings,
              "dropped_frames": dropped, "faults": faults["specs"],
              "rejected_frames": {"plant": _nonzero(plant_rejections),
                                  "controller": None if controller_rejections is None
                                  else _nonzero(controller_rejections)},  # type: ignore[arg-type]
              **(solver_meta(controller) if node is not None else {})},
    )  # fmt: skip
    result = BenchResult(
        run=run, log_path=bench.log_path, frames_logged=recorder.frames, interface=interface,
        channel=channel, gateway=gateway.stats, controller=node.stats if node else None,
        plant_rejections=plant_rejections, controller_rejections=controller_rejections,
        timing=timing, controller_process=process_report,
        auth="off" if key is None else "on",
        status=status, end_reasons=reasons, dropped=dropped, plausibility=plausibility,
        faults=faults, warnings=warnings, sessions=gateway.sessions.report.as_dict(),
    )  # fmt: skip
    raise_if_failed(failure, result, run.meta, log.rows)
    return result


def _run_loop(
    bench: BenchOptions,
    gateway: PlantGateway,
    plant_bus: can.BusABC,
    node: ControllerNode | None,
    ctrl_bus: can.BusABC | None,
    recorder: BusRecorder,
    n: int,
    ts: float,
    separate: bool,
    period: float,
    before_sample: Callable[[int], None] | None = None,
) -> dict[str, float]:
    """The plant's loop of the run's mode (``before_sample``: faults and process checks)."""
    if bench.mode == "lockstep":
        return _lockstep(gateway, plant_bus, node, ctrl_bus, recorder, n, ts,
                         bench.timeout if separate else None, bench.on_sample,
                         before_sample)  # fmt: skip
    return _realtime(gateway, plant_bus, recorder, n, period, bench.on_sample,
                     bench.stale_samples, before_sample)  # fmt: skip


def end_reasons(
    gateway: GatewayStats,
    controller: ControllerNodeStats | None,
    controller_died: list[str],
    timing: Mapping[str, float],
) -> list[str]:
    """Why a run that ran to its end is still not a clean run (empty: it is)."""
    reasons = list(controller_died)
    reasons += gateway.replacements
    if gateway.safe_stop_at is not None:
        reasons.append(f"plant safe stop at t = {gateway.safe_stop_at:.2f} s: "
                       f"{gateway.safe_stop_reason}")  # fmt: skip
    if gateway.controller_safe_stops:
        reasons.append(f"controller commanded {gateway.controller_safe_stops} safe stop(s) "
                       "(its input watchdog)")  # fmt: skip
    if controller is not None and controller.exit_reason:
        reasons.append(f"controller ended: {controller.exit_reason}")
    return reasons


def run_warnings(timing: Mapping[str, float]) -> list[str]:
    """What a run should not hide but that is no fault of the loop under test."""
    if timing.get("loop_stalls", 0.0) > 0:
        return [f"plant loop stalled {timing['loop_stalls']:.0f} time(s), longest "
                f"{timing['max_stall_ms']:.0f} ms (bound {timing['stall_bound_ms']:.0f} ms)"]
    return []


def run_status(completed: bool, failure: BaseException | None, reasons: list[str]) -> str:
    """``completed`` (clean), ``interrupted``, ``failed`` (an error) or ``faulted``."""
    if failure is not None:
        return "failed"
    if not completed:
        return "interrupted"
    return "faulted" if reasons else "completed"


def _nonzero(counts: Mapping[str, int]) -> dict[str, int]:
    return {reason: count for reason, count in counts.items() if count}


def _process_report(proc: subprocess.Popen[str]) -> dict[str, object]:
    """The JSON report a ``canloop controller`` prints last on stdout ({} if none)."""
    try:
        lines = (proc.stdout.read() if proc.stdout is not None else "").strip().splitlines()
        report = json.loads(lines[-1]) if lines else {}
    except (OSError, ValueError):
        return {}
    return report if isinstance(report, dict) else {}


def _stop_controller_process(proc: subprocess.Popen[str]) -> None:
    try:
        proc.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        proc.terminate()
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            proc.kill()


def _lockstep(
    gateway: PlantGateway,
    plant_bus: can.BusABC,
    node: ControllerNode | None,
    ctrl_bus: can.BusABC | None,
    recorder: BusRecorder,
    n: int,
    ts: float,
    timeout: float | None,
    on_sample: Callable[[int], None] | None = None,
    before_sample: Callable[[int], None] | None = None,
) -> dict[str, float]:
    """In-process (``node`` given): deliver, no waiting; a law that raises stops the run
    (CanloopError naming its error). Separate process: wait up to ``timeout`` per sample for
    the answer."""
    start = time.perf_counter()
    for k in range(n):
        check_interrupt()
        if before_sample is not None:
            before_sample(k)
        gateway.publish(k, k * ts)
        if node is not None and ctrl_bus is not None:
            errors = len(node.stats.listener_errors)
            drain(ctrl_bus, node)
            if len(node.stats.listener_errors) > errors:  # the law raised: stop, as sim does
                raise CanloopError(f"controller: {node.stats.listener_errors[errors]}")
        if timeout is None:
            drain(plant_bus, gateway)
        else:
            deadline = time.monotonic() + timeout
            while not gateway.answered(k):
                remaining = deadline - time.monotonic()
                if remaining <= 0 or drain(plant_bus, gateway, remaining, remaining) == 0:
                    break
        recorder.drain(budget=timeout)
        gateway.advance(k, lockstep=True)
        if on_sample is not None:
            on_sample(k)
    elapsed = time.perf_counter() - start
    return {"steps_per_s": n / elapsed if elapsed > 0 else float("nan"), "wall_s": elapsed}


def _realtime(
    gateway: PlantGateway,
    plant_bus: can.BusABC,
    recorder: BusRecorder,
    n: int,
    period: float,
    on_sample: Callable[[int], None] | None = None,
    stale_samples: int = 3,
    before_sample: Callable[[int], None] | None = None,
) -> dict[str, float]:
    """Wall-clock pacing. A sample that starts more than ``stale_samples`` periods late is a
    loop stall: counted, and the schedule restarts from now (no burst of catch-up samples)."""
    starts: list[float] = []
    latencies: list[float] = []
    late = 0
    stalls, max_stall, bound = 0, 0.0, stale_samples * period
    t0 = time.perf_counter() + 0.05
    for k in range(n):
        check_interrupt()
        if before_sample is not None:
            before_sample(k)
        scheduled = t0 + k * period
        gateway.prepare(k)  # while waiting: at the tick only the frames go out
        _sleep_until(scheduled)
        started = time.perf_counter()
        if started - scheduled > bound:
            stalls += 1
            max_stall = max(max_stall, started - scheduled)
            t0 = started - k * period  # re-anchor: the missed slots are not sent in a burst
        starts.append(started)
        gateway.publish(k, time.time())
        while not gateway.answered(k):
            # 0.9 period from the actual start, not the scheduled one: after a stall the
            # catch-up samples still get their answer (else each would count as missed)
            remaining = started + 0.9 * period - time.perf_counter()
            if remaining <= 0:
                break
            msg = plant_bus.recv(remaining)
            if msg is None:
                break
            try:
                gateway.on_message_received(msg, arrival=time.perf_counter())
            except Exception as error:
                gateway.on_error(error)
        if gateway.answered(k):
            latencies.append(time.perf_counter() - started)
        else:
            late += 1
        recorder.drain(budget=RECORD_BUDGET * period)
        gateway.advance(k, lockstep=False, now=time.perf_counter())
        if on_sample is not None:
            on_sample(k)
    jitter = [abs((b - a) - period) for a, b in itertools.pairwise(starts)]
    timing: dict[str, float] = {"period_ms": period * 1e3, "late_answers": float(late),
                                "loop_stalls": float(stalls), "max_stall_ms": max_stall * 1e3,
                                "stall_bound_ms": bound * 1e3}  # fmt: skip
    timing.update({f"jitter_{k}": v for k, v in percentiles_ms(jitter).items()})
    timing.update({f"latency_{k}": v for k, v in percentiles_ms(latencies).items()})
    return timing


def _sleep_until(deadline: float) -> None:
    """Sleep to within ~1 ms of ``deadline``, then spin (time.sleep alone overshoots)."""
    remaining = deadline - time.perf_counter()
    if remaining > 0.0015:
        time.sleep(remaining - 0.001)
    while time.perf_counter() < deadline:
        pass
