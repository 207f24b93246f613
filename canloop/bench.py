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
"""

from __future__ import annotations

import itertools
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

from can_bridge.bus import open_bus, resolve_bus_config
from can_bridge.codec import RunState
from can_bridge.controller_node import ControllerNode, ControllerNodeStats
from can_bridge.gateway import GatewayStats, PlantGateway
from can_bridge.recorder import BusRecorder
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
from core.interrupts import check_interrupt
from core.metrics import compute_metrics
from core.runlog import SignalLog
from core.scenario import Scenario

Mode = Literal["lockstep", "realtime"]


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
    startup_timeout: float = 60.0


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

    def summary(self) -> dict[str, object]:
        g = self.gateway
        out: dict[str, object] = {
            "interface": self.interface,
            "channel": self.channel,
            "bus_log": str(self.log_path),
            "frames_logged": self.frames_logged,
            "samples": g.samples,
            "missed_commands": g.missed_commands,
            "plant_safe_stop_at": g.safe_stop_at,
            "plant_safe_stop_reason": g.safe_stop_reason,
            "controller_safe_stop_commands": g.controller_safe_stops,
            "plant_rejections": self.plant_rejections,
            "plant_listener_errors": g.listener_errors,
            "timing": self.timing,
        }
        if self.controller is not None:
            out["controller_samples"] = self.controller.samples
            out["controller_watchdog_stops"] = self.controller.safe_stop_commands
            out["controller_rejections"] = self.controller_rejections
            out["controller_listener_errors"] = self.controller.listener_errors
        return out


def drain(bus: can.BusABC, listener: can.Listener, timeout: float = 0.0) -> int:
    """Deliver every waiting frame to ``listener`` (errors go to its ``on_error``)."""
    count = 0
    msg = bus.recv(timeout)
    while msg is not None:
        try:
            listener.on_message_received(msg)
        except Exception as error:  # a raising listener must not stop the loop
            listener.on_error(error)
        count += 1
        msg = bus.recv(0.0)
    return count


def serve(
    bus: can.BusABC,
    node: ControllerNode,
    stop: threading.Event | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> None:
    """Controller-side loop: receive, run the law, watch the inputs; ends on FINISHED."""
    poll = node.ts / 4.0
    while not node.stats.finished and not (stop is not None and stop.is_set()):
        if threading.current_thread() is threading.main_thread():
            check_interrupt()
        drain(bus, node, poll)
        node.check_inputs(clock())


def percentiles_ms(values: list[float]) -> dict[str, float]:
    if not values:
        return {"p50_ms": float("nan"), "p99_ms": float("nan"), "max_ms": float("nan")}
    a = np.asarray(values) * 1e3
    return {"p50_ms": float(np.percentile(a, 50)), "p99_ms": float(np.percentile(a, 99)),
            "max_ms": float(np.max(a))}  # fmt: skip


def _controller_argv(
    law: str, interface: str, channel: str, ts: float, wheelbase: float,
    gains: Mapping[str, float], options: Mapping[str, object], stale_after: float,
) -> list[str]:  # fmt: skip
    argv = [sys.executable, "-m", "canloop", "controller", "--law", law,
            "--interface", interface, "--channel", channel, "--ts", repr(ts),
            "--wheelbase", repr(wheelbase), "--stale-after", repr(stale_after)]  # fmt: skip
    for name, value in gains.items():
        argv += ["--gain", f"{name}={value!r}"]
    for name, value in options.items():
        argv += ["--option", f"{name}={value}"]
    return argv


def _start_controller_process(argv: list[str], timeout: float) -> subprocess.Popen[str]:
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})  # fmt: skip
    assert proc.stdout is not None
    ready: list[str] = []
    reader = threading.Thread(target=lambda: ready.append(proc.stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout)
    if not ready or not ready[0].startswith("ready"):
        proc.kill()
        _, err = proc.communicate(timeout=5)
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
    if plant_factory is None:
        plant_factory = fmu_plant_factory(fmi_version)
    log = SignalLog(n)
    buses: list[can.BusABC] = []
    proc: subprocess.Popen[str] | None = None
    node: ControllerNode | None = None
    ctrl_bus: can.BusABC | None = None
    stop = threading.Event()
    worker: threading.Thread | None = None
    timing: dict[str, float] = {}
    completed = False
    failure: Exception | None = None
    plant = plant_factory(params)
    try:
        plant_bus = open_bus(interface, channel)
        buses.append(plant_bus)
        record_bus = open_bus(interface, channel)
        buses.append(record_bus)
        if separate and bench.spawn_controller:
            argv = _controller_argv(law, interface, channel, ts, wheelbase_of(params),
                                    merged_gains, merged_options, stale_after)  # fmt: skip
            proc = _start_controller_process(argv, bench.startup_timeout)
        elif not separate:
            ctrl_bus = open_bus(interface, channel)
            buses.append(ctrl_bus)
            realtime = bench.mode == "realtime"
            node = ControllerNode(controller, ctrl_bus.send, ts, stale_after=stale_after,
                                  clock=time.perf_counter if realtime else None)  # fmt: skip
            if realtime:
                worker = threading.Thread(target=serve, daemon=True,
                                          args=(ctrl_bus, node, stop, time.perf_counter))
                worker.start()
        gateway = PlantGateway(plant, reference, ts, plant_bus.send, log,
                               stale_samples=bench.stale_samples)  # fmt: skip
        with BusRecorder(bench.log_path, record_bus) as recorder:
            try:
                if bench.mode == "lockstep":
                    timing = _lockstep(gateway, plant_bus, node, ctrl_bus, recorder, n, ts,
                                       bench.timeout if separate else None)  # fmt: skip
                else:
                    timing = _realtime(gateway, plant_bus, recorder, n, period)
                completed = True
            except KeyboardInterrupt:
                completed = False  # keep everything recorded so far
            except Exception as error:  # also kept: the partial run goes to the run folder
                failure = error
            finally:
                gateway.finish(n * ts if bench.mode == "lockstep" else time.time(),
                               RunState.FINISHED if completed else RunState.ABORTED)
                if node is not None and ctrl_bus is not None and worker is None:
                    drain(ctrl_bus, node)
                stop.set()
                if worker is not None:
                    worker.join(2.0)
                if proc is not None:
                    _stop_controller_process(proc)
                if interface != "virtual":
                    recorder.settle()
    finally:
        stop.set()
        if proc is not None and proc.poll() is None:
            proc.kill()
        for bus in buses:
            bus.shutdown()
        close_plant(plant)
    columns = recorded_columns(log, failure)
    run = RunResult(
        scenario=scenario, law=law, gains=merged_gains, options=dict(merged_options),
        plant_parameters=params, quantized=True, columns=columns,
        metrics=compute_metrics(columns, ts), completed=completed,
        meta={"samples_planned": n, "ts": ts, "fmi_version": fmi_version, "transport": "can",
              "mode": bench.mode, **(solver_meta(controller) if node is not None else {})},
    )  # fmt: skip
    result = BenchResult(
        run=run, log_path=bench.log_path, frames_logged=recorder.frames, interface=interface,
        channel=channel, gateway=gateway.stats, controller=node.stats if node else None,
        plant_rejections=gateway.codec.rejections.as_dict(),
        controller_rejections=node.codec.rejections.as_dict() if node else None, timing=timing,
    )  # fmt: skip
    raise_if_failed(failure, result, run.meta, log.rows)
    return result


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
) -> dict[str, float]:
    """In-process (``node`` given): deliver, no waiting; a law that raises stops the run
    (CanloopError naming its error). Separate process: wait up to ``timeout`` per sample for
    the answer."""
    start = time.perf_counter()
    for k in range(n):
        check_interrupt()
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
                if remaining <= 0 or drain(plant_bus, gateway, remaining) == 0:
                    break
        recorder.drain()
        gateway.advance(k, lockstep=True)
    elapsed = time.perf_counter() - start
    return {"steps_per_s": n / elapsed if elapsed > 0 else float("nan"), "wall_s": elapsed}


def _realtime(
    gateway: PlantGateway,
    plant_bus: can.BusABC,
    recorder: BusRecorder,
    n: int,
    period: float,
) -> dict[str, float]:
    starts: list[float] = []
    latencies: list[float] = []
    late = 0
    t0 = time.perf_counter() + 0.05
    for k in range(n):
        check_interrupt()
        scheduled = t0 + k * period
        _sleep_until(scheduled)
        started = time.perf_counter()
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
        recorder.drain()
        gateway.advance(k, lockstep=False, now=time.perf_counter())
    jitter = [abs((b - a) - period) for a, b in itertools.pairwise(starts)]
    timing: dict[str, float] = {"period_ms": period * 1e3, "late_answers": float(late)}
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
