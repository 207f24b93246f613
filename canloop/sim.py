"""The closed loop without CAN, wired: the FMU plant (fmpy), the law from the registry and,
with ``quantize=True``, the CAN codec's resolutions (``core.loop`` does the stepping)."""

from __future__ import annotations

from collections.abc import Callable, Mapping

from controllers.registry import make_controller
from core.controller import Controller
from core.loop import (
    PlantLike,
    RunAbortedError,
    RunResult,
    close_plant,
    plant_parameters,
    raise_if_failed,
    recorded_columns,
    sample_count,
    step_closed_loop,
)
from core.metrics import compute_metrics
from core.scenario import Scenario
from fmu.variables import BY_NAME

__all__ = [
    "PlantLike",
    "RunAbortedError",
    "RunResult",
    "close_plant",
    "fmu_plant_factory",
    "plant_parameters",
    "raise_if_failed",
    "recorded_columns",
    "resolve_controller",
    "run_closed_loop",
    "sample_count",
    "wheelbase_of",
]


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
    from canloop.laws import resolve_law

    resolve_law(law)  # bundled, entry point or package.module:Class (CanloopError if none)
    merged_gains = {**scenario.gains.get(law, {}), **(gains or {})}
    merged_options = {**scenario.controller_options.get(law, {}), **(options or {})}
    controller = make_controller(
        law, wheelbase=wheelbase_of(params), gains=merged_gains, options=merged_options
    )
    return controller, merged_gains, merged_options


def solver_meta(controller: Controller) -> dict[str, object]:
    """``{"solver": {...}}`` for a law that reports solve times (the MPC), else ``{}``."""
    stats = getattr(controller, "solver_stats", None)
    return {"solver": stats()} if callable(stats) else {}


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
    on_sample: Callable[[int], None] | None = None,
) -> RunResult:
    """Run ``law`` on ``scenario`` in lockstep; returns the log and its metrics.

    An interrupt (SIGINT/SIGTERM, taken between samples, see core.interrupts) ends the
    loop early; what was recorded is kept and the result is marked ``completed=False``.
    """
    ts = scenario.ts
    n = sample_count(scenario, steps)
    params = plant_parameters(scenario, plant_overrides)
    controller, merged_gains, merged_options = resolve_controller(
        scenario, law, gains, options, params
    )
    if plant_factory is None:
        plant_factory = fmu_plant_factory(fmi_version)
    quantizer = None
    if quantize:
        from can_bridge.codec import Codec

        quantizer = Codec()
    outcome = step_closed_loop(scenario, controller, plant_factory(params), n, quantizer,
                               on_sample)
    log, completed, failure = outcome.log, outcome.completed, outcome.failure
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
        meta={"samples_planned": n, "ts": ts, "fmi_version": fmi_version,
              **solver_meta(controller)},
    )
    raise_if_failed(failure, result, result.meta, log.rows)
    return result


