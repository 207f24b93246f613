"""Closed loop without CAN: plant FMU (fmpy) + reference + controller, lockstep at Ts.

One sample k (t_k = k Ts), in the order a real bench sees it::

    measurement_k = plant outputs at t_k          (noisy; the controller's input)
    reference_k   = planner sub-waypoint k        (paper Section IV)
    command_k     = controller.step(measurement_k, reference_k, Ts)
    log row k     (true pose, measurement, reference, errors, command, internals)
    plant.set_command(command_k); plant.do_step(Ts)   -> t_{k+1}

With ``quantize=True`` the measurement, the reference and the command pass through the DBC
(encode -> decode by cantools), i.e. exactly what the CAN loop delivers, so the CAN run can be
compared with this one bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from canloop.errors import CanloopError
from canloop.interrupts import check_interrupt
from canloop.metrics import RunMetrics, compute_metrics
from canloop.runlog import SignalLog
from canloop.scenario import Scenario
from controllers.error_model import reference_frame_errors
from controllers.registry import Controller, make_controller
from controllers.types import Command, ReferenceSample, VehiclePose
from fmu.variables import BY_NAME


class PlantLike(Protocol):
    """What the loop needs of a plant (``fmu.plant.Plant`` or a plain-numpy model)."""

    def set_command(self, steering_angle: float, speed: float) -> None: ...
    def do_step(self, dt: float) -> None: ...
    def measurement(self) -> VehiclePose: ...
    def truth(self) -> VehiclePose: ...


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


def fmu_plant_factory(fmi_version: int = 2) -> Callable[[dict[str, float | int | bool]], PlantLike]:
    """The default plant: the FMU of ``fmi_version`` through fmpy."""
    from fmu.plant import Plant

    def factory(params: dict[str, float | int | bool]) -> PlantLike:
        return Plant(params, fmi_version=fmi_version)

    return factory


def wheelbase_of(params: Mapping[str, float | int | bool]) -> float:
    return float(params.get("wheelbase", BY_NAME["wheelbase"].start))


def resolve_controller(
    scenario: Scenario,
    law: str,
    gains: Mapping[str, float] | None,
    options: Mapping[str, object] | None,
    params: Mapping[str, float | int | bool],
) -> tuple[Controller, dict[str, float], dict[str, object]]:
    """The controller of a run: scenario gains/options, then overrides; the plant's wheelbase."""
    merged_gains = {**scenario.gains.get(law, {}), **(gains or {})}
    merged_options = {**scenario.controller_options.get(law, {}), **(options or {})}
    controller = make_controller(
        law, wheelbase=wheelbase_of(params), gains=merged_gains, options=merged_options
    )
    return controller, merged_gains, merged_options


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


def run_closed_loop(
    scenario: Scenario,
    law: str,
    *,
    gains: Mapping[str, float] | None = None,
    options: Mapping[str, object] | None = None,
    plant_overrides: Mapping[str, float | int | bool] | None = None,
    quantize: bool = False,
    fmi_version: int = 2,
    steps: int | None = None,
    plant_factory: Callable[[dict[str, float | int | bool]], PlantLike] | None = None,
) -> RunResult:
    """Run ``law`` on ``scenario`` in lockstep; returns the log and its metrics.

    An interrupt (SIGINT/SIGTERM, taken between samples, see canloop.interrupts) ends the
    loop early; what was recorded is kept and the result is marked ``completed=False``.
    """
    reference = scenario.build_reference()
    ts = scenario.ts
    n = sample_count(scenario, steps)
    params = plant_parameters(scenario, plant_overrides)
    controller, merged_gains, merged_options = resolve_controller(
        scenario, law, gains, options, params
    )
    if plant_factory is None:
        plant_factory = fmu_plant_factory(fmi_version)
    codec = None
    if quantize:
        from can_bridge.codec import Codec

        codec = Codec()

    log = SignalLog(n)
    completed = False
    failure: Exception | None = None
    plant = plant_factory(params)
    try:
        for k in range(n):
            check_interrupt()
            t = k * ts
            meas = plant.measurement()
            ref = reference.sample(k)
            if codec is not None:
                meas = codec.quantize_pose(meas)
                ref = codec.quantize_reference(ref)
            cmd = controller.step(meas, ref, ts)
            internals = controller.internals
            if codec is not None:  # what the controller node puts on the bus
                cmd = codec.quantize_command(cmd, saturate=True)
                internals = {**internals, **codec.quantize_diagnostics(internals, saturate=True)}
            log.append(np.array(log_row(t, plant.truth(), meas, ref, cmd, internals)))
            plant.set_command(cmd.steering_angle, cmd.speed)
            plant.do_step(ts)
        completed = True
    except KeyboardInterrupt:
        completed = False
    except Exception as error:  # kept: every sample recorded so far goes to the run folder
        failure = error
    finally:
        close_plant(plant)
    columns = recorded_columns(log, failure)
    result = RunResult(
        scenario=scenario,
        law=law,
        gains=merged_gains,
        options=dict(merged_options),
        plant_parameters=params,
        quantized=quantize,
        columns=columns,
        metrics=compute_metrics(columns, ts),
        completed=completed,
        meta={"samples_planned": n, "ts": ts, "fmi_version": fmi_version},
    )
    raise_if_failed(failure, result, result.meta, log.rows)
    return result


def close_plant(plant: PlantLike) -> None:
    """Close the plant if it has resources (the FMU does; a plain-numpy model does not)."""
    close = getattr(plant, "close", None)
    if close is not None:
        close()


def recorded_columns(log: SignalLog, failure: BaseException | None) -> dict[str, np.ndarray]:
    """The log's columns; with no sample recorded, the failure itself (or a one-line error)."""
    if log.rows == 0:
        if failure is not None:
            raise failure
        raise CanloopError("the run ended before its first sample")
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
