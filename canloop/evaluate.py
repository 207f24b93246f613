"""One run of the bench as a pure function of its description: the evaluation that
``canloop study`` maps over its cells and ``canloop tune`` calls for every candidate gain set.

    spec = RunSpec(scenario="paper", law="smc", gains={"P2": 2.0}, plant={"seed": 7})
    evaluation = evaluate(spec)        # never raises for a failing run: status + error
    evaluation.metrics["max_lateral_error"]

Transports: ``sim`` (in-process), ``sim-quantized`` (in-process through the DBC's
resolutions, equal bit for bit to a CAN run) and ``can`` (lockstep over python-can's
in-process ``virtual`` bus, the bus log in a temporary folder that is removed afterwards).
The result depends on the spec alone, never on which process or machine runs it.

Plant variants beyond plain overrides (all applied here, in the application layer):
``plant_scale`` multiplies a parameter's value (the scenario's, else the FMU default, after
``plant``), ``noise_scale`` multiplies every sensor and process noise std, and
``command_delay`` = k holds each command back k samples before the plant applies it
(:class:`DelayedPlant`; the first k samples apply the plant's initial steering and speed).
"""

from __future__ import annotations

import math
import tempfile
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from core.errors import CanloopError
from core.loop import PlantLike, RunAbortedError, RunResult
from core.metrics import RunMetrics
from core.types import VehiclePose

Transport = Literal["sim", "sim-quantized", "can"]
TRANSPORTS: tuple[str, ...] = ("sim", "sim-quantized", "can")

#: Status of an evaluation: every sample ran / the run stopped on an error / it could not start.
Status = Literal["ok", "failed", "error"]

METRIC_NAMES: tuple[str, ...] = tuple(RunMetrics.__dataclass_fields__)

#: Figures of the scenario's reference recorded beside the metrics (NaN when it did not load).
REFERENCE_NAMES: tuple[str, ...] = ("ref_max_speed", "ref_mean_speed", "ref_max_curvature",
                                    "ref_duration")

PlantFactory = Callable[[dict[str, float | int | bool]], PlantLike]


@dataclass(frozen=True)
class RunSpec:
    """Everything that determines one run. ``plant`` holds FMU parameter overrides (``seed``
    among them); ``scenario`` is a bundled name or a TOML path."""

    scenario: str
    law: str
    gains: Mapping[str, float] = field(default_factory=dict)
    options: Mapping[str, object] = field(default_factory=dict)
    plant: Mapping[str, float | int | bool] = field(default_factory=dict)
    transport: Transport = "sim"
    steps: int | None = None
    fmi_version: int = 2
    command_delay: int = 0
    noise_scale: float = 1.0
    plant_scale: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.transport not in TRANSPORTS:
            raise CanloopError(
                f"unknown transport {self.transport!r} (choose one of {', '.join(TRANSPORTS)})"
            )
        delay = self.command_delay
        if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
            raise CanloopError(f"command_delay must be an integer >= 0, got {delay!r}")
        if not (math.isfinite(self.noise_scale) and self.noise_scale >= 0.0):
            raise CanloopError(f"noise_scale must be finite and >= 0, got {self.noise_scale!r}")
        for name, factor in self.plant_scale.items():
            if not math.isfinite(factor):
                raise CanloopError(f"plant_scale.{name} must be finite, got {factor!r}")


@dataclass
class Evaluation:
    """Outcome of one run: its metrics (NaN when it could not start), status and wall time."""

    spec: RunSpec
    status: Status
    metrics: dict[str, float]
    error: str | None
    wall_time: float
    samples: int
    reference: dict[str, float] = field(default_factory=dict)

    def as_row(self) -> dict[str, object]:
        """Flat record: the spec's fields, every metric, status, error and wall time."""
        row: dict[str, object] = {
            "scenario": self.spec.scenario,
            "law": self.spec.law,
            "transport": self.spec.transport,
        }
        row.update({f"gain.{k}": v for k, v in sorted(self.spec.gains.items())})
        row.update({f"option.{k}": v for k, v in sorted(self.spec.options.items())})
        row.update({f"plant.{k}": v for k, v in sorted(self.spec.plant.items())})
        row.update({f"scale.{k}": v for k, v in sorted(self.spec.plant_scale.items())})
        row.update(command_delay=self.spec.command_delay, noise_scale=self.spec.noise_scale)
        row.update(self.metrics)
        row.update({name: self.reference.get(name, math.nan) for name in REFERENCE_NAMES})
        row.update(status=self.status, error=self.error or "", wall_time=self.wall_time)
        return row


def _nan_metrics() -> dict[str, float]:
    return {name: math.nan for name in METRIC_NAMES}


def _one_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__


class DelayedPlant:
    """A plant that applies each command ``delay`` samples after it was set (one sample =
    one ``do_step``); until then it applies ``initial`` (steering angle, speed)."""

    def __init__(self, plant: PlantLike, delay: int, initial: tuple[float, float]) -> None:
        self.plant = plant
        self.pending: deque[tuple[float, float]] = deque([initial] * delay)

    def set_command(self, steering_angle: float, speed: float) -> None:
        self.pending.append((steering_angle, speed))
        self.plant.set_command(*self.pending.popleft())

    def do_step(self, dt: float) -> None:
        self.plant.do_step(dt)

    def measurement(self) -> VehiclePose:
        return self.plant.measurement()

    def truth(self) -> VehiclePose:
        return self.plant.truth()

    def close(self) -> None:
        close = getattr(self.plant, "close", None)
        if close is not None:
            close()


def delayed_factory(factory: PlantFactory, delay: int) -> PlantFactory:
    """``factory`` with every plant wrapped in a :class:`DelayedPlant` of ``delay`` samples."""

    def make(params: dict[str, float | int | bool]) -> PlantLike:
        initial = (float(params.get("steering0", 0.0)), float(params.get("speed0", 0.0)))
        return DelayedPlant(factory(params), delay, initial)

    return make


def noise_parameters() -> tuple[str, ...]:
    """The FMU's sensor and process noise stds (what ``noise_scale`` multiplies)."""
    from fmu.variables import BY_NAME, PARAMETERS

    return tuple(name for name in PARAMETERS
                 if (name.startswith("noise_") or name.startswith("process_noise_"))
                 and BY_NAME[name].kind == "Real")  # fmt: skip


def plant_overrides(spec: RunSpec, scenario_plant: Mapping[str, float | int | bool]
                    ) -> dict[str, float | int | bool]:
    """The FMU overrides of ``spec``: ``plant``, then ``plant_scale`` and ``noise_scale``
    applied to the value in force (override, else scenario, else FMU default)."""
    from fmu.variables import BY_NAME

    overrides: dict[str, float | int | bool] = dict(spec.plant)
    scales = dict(spec.plant_scale)
    if spec.noise_scale != 1.0:
        for name in noise_parameters():
            scales[name] = scales.get(name, 1.0) * spec.noise_scale
    if "wheelbase" in scales:  # the car scales as a whole: a + b = l stays true (the FMU checks)
        for name in ("cog_to_front", "cog_to_rear"):
            if name not in scales and name not in overrides:
                scales[name] = scales["wheelbase"]
    for name, factor in scales.items():
        variable = BY_NAME.get(name)
        if variable is None or variable.kind != "Real":
            raise CanloopError(f"plant_scale: {name!r} is not a real FMU parameter")
        value = overrides.get(name, scenario_plant.get(name, variable.start))
        overrides[name] = float(value) * factor  # type: ignore[arg-type]
    return overrides


def reference_figures(scenario: object) -> dict[str, float]:
    """Max and mean speed, max |curvature| (|omega / v| where v > 0.1 m/s) and duration."""
    import numpy as np

    reference = scenario.build_reference()  # type: ignore[attr-defined]
    moving = reference.speed > 0.1
    curvature = np.abs(reference.yaw_rate[moving] / reference.speed[moving])
    return {
        "ref_max_speed": float(np.max(reference.speed)),
        "ref_mean_speed": float(np.mean(reference.speed)),
        "ref_max_curvature": float(np.max(curvature)) if curvature.size else 0.0,
        "ref_duration": float(reference.duration),
    }


_SCENARIOS: dict[tuple[str, int | None], object] = {}
_SCENARIO_CACHE_SIZE = 64


def cached_scenario(name: str) -> object:
    """``load_scenario(name)``, kept per process (with its planned reference) for the next
    run of the same scenario; a file is reloaded when its modification time changes."""
    from canloop.scenarios import load_scenario
    from scenarios import SCENARIO_DIR

    candidates = (Path(name), SCENARIO_DIR / f"{name}.toml")
    stamp = next((c.stat().st_mtime_ns for c in candidates if c.is_file()), None)
    key = (name, stamp)
    scenario = _SCENARIOS.get(key)
    if scenario is None:
        scenario = load_scenario(name)
        if len(_SCENARIOS) >= _SCENARIO_CACHE_SIZE:
            _SCENARIOS.pop(next(iter(_SCENARIOS)))
        _SCENARIOS[key] = scenario
    return scenario


def run_spec(
    spec: RunSpec,
    *,
    plant_factory: PlantFactory | None = None,
) -> RunResult:
    """Run ``spec`` and return the full result (raises like ``canloop sim``/``run`` do)."""
    scenario: Any = cached_scenario(spec.scenario)
    if spec.command_delay:
        if plant_factory is None:
            from canloop.sim import fmu_plant_factory

            plant_factory = fmu_plant_factory(spec.fmi_version)
        plant_factory = delayed_factory(plant_factory, spec.command_delay)
    common = dict(
        gains=dict(spec.gains), options=dict(spec.options),
        plant_overrides=plant_overrides(spec, scenario.plant),
        fmi_version=spec.fmi_version, steps=spec.steps, plant_factory=plant_factory,
    )  # fmt: skip
    if spec.transport == "can":
        from canloop.bench import BenchOptions, run_bench

        with tempfile.TemporaryDirectory(prefix="canloop-eval-") as tmp:
            options = BenchOptions(mode="lockstep", interface="virtual",
                                   log_path=Path(tmp) / "bus.log")  # fmt: skip
            return run_bench(scenario, spec.law, options, **common).run  # type: ignore[arg-type]
    from canloop.sim import run_closed_loop

    return run_closed_loop(
        scenario, spec.law, quantize=spec.transport == "sim-quantized", **common  # type: ignore[arg-type]
    )


def evaluate(
    spec: RunSpec,
    *,
    plant_factory: PlantFactory | None = None,
) -> Evaluation:
    """Run ``spec``; a run that fails is recorded (status and one-line error), never raised.

    ``failed``: the run started and stopped on an error (metrics of the samples recorded
    before it); ``error``: it could not start (bad scenario, law, gain or parameter).
    KeyboardInterrupt is not caught: an interrupted study stops.
    """
    start = time.perf_counter()
    try:
        result = run_spec(spec, plant_factory=plant_factory)
    except RunAbortedError as aborted:
        partial = aborted.result
        metrics = asdict(partial.metrics) if isinstance(partial, RunResult) else _nan_metrics()
        samples = int(metrics.get("samples", 0) or 0)
        figures = reference_figures(partial.scenario) if isinstance(partial, RunResult) else {}
        return Evaluation(spec, "failed", metrics, _one_line(aborted),
                          time.perf_counter() - start, samples, figures)  # fmt: skip
    except (CanloopError, ValueError, OSError) as error:
        return Evaluation(spec, "error", _nan_metrics(), _one_line(error),
                          time.perf_counter() - start, 0)  # fmt: skip
    metrics = asdict(result.metrics)
    status: Status = "ok" if result.completed else "failed"
    error = None if result.completed else "interrupted"
    return Evaluation(spec, status, metrics, error, time.perf_counter() - start,
                      int(result.metrics.samples), reference_figures(result.scenario))  # fmt: skip
