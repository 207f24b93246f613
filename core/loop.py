"""The closed loop, one sample at a time: plant + reference + controller, lockstep at Ts.

One sample k (t_k = k Ts), in the order a real bench sees it::

    measurement_k = plant outputs at t_k          (noisy; the controller's input)
    reference_k   = planner sub-waypoint k        (paper Section IV)
    command_k     = controller.step(measurement_k, reference_k, Ts)
    log row k     (true pose, measurement, reference, errors, command, internals)
    plant.set_command(command_k); plant.do_step(Ts)   -> t_{k+1}

With a ``quantizer`` (the CAN codec's, see ``can_bridge.codec.Codec``) the measurement, the
reference and the command pass through the DBC's resolutions, i.e. exactly what the CAN loop
delivers, so a CAN run can be compared with this one bit for bit. The plant and the controller
are given (protocols ``PlantLike`` and ``core.controller.Controller``): this layer builds
neither.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from core.controller import Controller
from core.error_model import reference_frame_errors
from core.errors import CanloopError
from core.interrupts import check_interrupt, interruptible
from core.metrics import RunMetrics
from core.runlog import SignalLog
from core.scenario import Scenario
from core.types import Command, ReferenceSample, VehiclePose


class PlantLike(Protocol):
    """What the loop needs of a plant (``fmu.plant.Plant`` or a plain-numpy model)."""

    def set_command(self, steering_angle: float, speed: float) -> None: ...
    def do_step(self, dt: float) -> None: ...
    def measurement(self) -> VehiclePose: ...
    def truth(self) -> VehiclePose: ...


class Quantizer(Protocol):
    """The DBC's resolutions applied to what crosses the bus (``can_bridge.codec.Codec``)."""

    def quantize_pose(self, pose: VehiclePose) -> VehiclePose: ...
    def quantize_reference(self, reference: ReferenceSample) -> ReferenceSample: ...
    def quantize_command(self, command: Command, saturate: bool = False) -> Command: ...
    def quantize_diagnostics(
        self, internals: Mapping[str, float], saturate: bool = False
    ) -> dict[str, float]: ...


@dataclass
class RunResult:
    scenario: Scenario
    law: str
    gains: dict[str, float]
    options: dict[str, object]
    plant_parameters: dict[str, float | int | bool]
    quantized: bool
    columns: dict[str, np.ndarray]
    metrics: RunMetrics
    completed: bool
    meta: dict[str, object] = field(default_factory=dict)


def plant_parameters(
    scenario: Scenario, overrides: Mapping[str, float | int | bool] | None = None
) -> dict[str, float | int | bool]:
    """FMU parameters of a scenario: its [plant] table, the initial pose, then overrides."""
    pose = scenario.initial_pose()
    params: dict[str, float | int | bool] = dict(scenario.plant)
    params.update(x0=pose.x, y0=pose.y, yaw0=pose.yaw, speed0=pose.speed)
    params.update(overrides or {})
    return params


def sample_count(scenario: Scenario, steps: int | None = None) -> int:
    """Samples of a run: the reference's length, cut by ``duration`` and by ``steps``."""
    n = len(scenario.build_reference())
    if steps is not None:
        n = min(n, steps)
    if scenario.duration is not None:
        n = min(n, round(scenario.duration / scenario.ts))
    return n


def log_row(
    t: float,
    truth: VehiclePose,
    meas: VehiclePose,
    ref: ReferenceSample,
    cmd: Command,
    internals: Mapping[str, float],
) -> list[float]:
    err = reference_frame_errors(truth, ref)
    return [
        t,
        truth.x, truth.y, truth.yaw, truth.speed, truth.yaw_rate, truth.steering_angle,
        meas.x, meas.y, meas.yaw, meas.speed, meas.yaw_rate,
        ref.x, ref.y, ref.yaw, ref.speed, ref.yaw_rate, ref.accel, ref.yaw_accel,
        err.xe, err.ye, err.theta_e,
        cmd.steering_angle, cmd.speed,
        internals["xe"], internals["ye"], internals["theta_e"],
        internals["s1"], internals["s2"], internals["omega_cmd"], internals["status"],
    ]  # fmt: skip


def close_plant(plant: PlantLike) -> None:
    """Close the plant if it has resources (the FMU does; a plain-numpy model does not)."""
    close = getattr(plant, "close", None)
    if close is not None:
        close()


def recorded_columns(log: SignalLog, failure: BaseException | None) -> dict[str, np.ndarray]:
    """The log's columns (none at all for a run interrupted before its first sample); with no
    sample recorded and a failure, the failure itself."""
    if log.rows == 0 and failure is not None:
        raise failure
    return log.columns()


class RunAbortedError(CanloopError):
    """The loop stopped on an error; ``result`` holds every sample recorded before it."""

    def __init__(self, message: str, result: object) -> None:
        super().__init__(message)
        self.result = result


def raise_if_failed(
    failure: BaseException | None, result: object, meta: dict[str, object], samples: int
) -> None:
    """Raise RunAbortedError (from ``failure``) with the partial ``result``, if it failed;
    the error is also noted in ``meta`` (the run's run.json)."""
    if failure is None:
        return
    text = str(failure).strip().splitlines()[0] if str(failure).strip() else ""
    meta["error"] = f"{type(failure).__name__}: {text}"
    raise RunAbortedError(f"run stopped after {samples} samples: {text or type(failure).__name__}",
                     result) from failure  # fmt: skip


@dataclass
class LoopOutcome:
    """What :func:`step_closed_loop` recorded: the log, whether every sample ran, and the
    error that stopped it (None on a complete or interrupted run)."""

    log: SignalLog
    completed: bool
    failure: Exception | None


def step_closed_loop(
    scenario: Scenario,
    controller: Controller,
    plant: PlantLike,
    samples: int,
    quantizer: Quantizer | None = None,
    on_sample: Callable[[int], None] | None = None,
) -> LoopOutcome:
    """Run ``samples`` samples of ``scenario`` (see the module docstring); closes the plant.

    An interrupt (SIGINT/SIGTERM, taken between samples, see core.interrupts) ends the loop
    early; what was recorded is kept and the outcome is marked not completed. Any other error
    is kept in ``failure`` with every sample recorded before it.
    """
    log = SignalLog(samples)
    completed = False
    failure: Exception | None = None
    try:
        with interruptible():
            _run_samples(scenario, controller, plant, samples, quantizer, on_sample, log)
        completed = True
    except KeyboardInterrupt:
        completed = False
    except Exception as error:  # kept: every sample recorded so far goes to the run folder
        failure = error
    finally:
        close_plant(plant)
    return LoopOutcome(log, completed, failure)


def _run_samples(
    scenario: Scenario,
    controller: Controller,
    plant: PlantLike,
    samples: int,
    quantizer: Quantizer | None,
    on_sample: Callable[[int], None] | None,
    log: SignalLog,
) -> None:
    reference = scenario.build_reference()
    ts = scenario.ts
    for k in range(samples):
        check_interrupt()
        t = k * ts
        meas = plant.measurement()
        ref = reference.sample(k)
        if quantizer is not None:
            meas = quantizer.quantize_pose(meas)
            ref = quantizer.quantize_reference(ref)
        cmd = controller.step(meas, ref, ts)
        internals = controller.internals
        if quantizer is not None:  # what the controller node puts on the bus
            cmd = quantizer.quantize_command(cmd, saturate=True)
            quantized = quantizer.quantize_diagnostics(internals, saturate=True)
            internals = {**internals, **quantized}
        log.append(np.array(log_row(t, plant.truth(), meas, ref, cmd, internals)))
        plant.set_command(cmd.steering_angle, cmd.speed)
        plant.do_step(ts)
        if on_sample is not None:  # progress display (the application's)
            on_sample(k)
