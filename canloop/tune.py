"""Gain tuning: differential evolution (scipy) over a set of scenarios, every candidate run
through :func:`canloop.evaluate.evaluate` -- the evaluation ``canloop study`` maps.

    cost(p) = sum over scenarios of
                w_max max|ye| + w_rms rms(ye)          [m]     (true pose, reference frame)
              + w_rate rms(phi_c')                      [rad/s]
              + w_stability   if the run failed, stopped or max|ye| > stable_bound

Parameters are searched in log space between their bounds (default: the law's default / 4 to
x 4). Deterministic: scipy's differential_evolution with a fixed seed, serial evaluation
(workers=1), no polishing; the default gains are in the initial population (x0), so the
result is never worse than the defaults on the tuning set.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from canloop.evaluate import Evaluation, RunSpec, Transport, evaluate
from core.errors import CanloopError


@dataclass(frozen=True)
class CostWeights:
    """Weights of the tuning cost (module docstring)."""

    max_lateral: float = 1.0  # per m
    rms_lateral: float = 1.0  # per m
    steering_rate: float = 0.01  # per rad/s
    stability: float = 10.0  # per unstable or failed scenario
    stable_bound: float = 0.5  # m

    def cost(self, evaluation: Evaluation) -> float:
        m = evaluation.metrics
        values = (m.get("max_lateral_error", math.nan), m.get("rms_lateral_error", math.nan),
                  m.get("rms_steering_rate", math.nan))  # fmt: skip
        if evaluation.status != "ok" or not all(math.isfinite(v) for v in values):
            return self.stability + 10.0 * self.stable_bound * (self.max_lateral + self.rms_lateral)
        max_lat, rms_lat, rate = values
        cost = self.max_lateral * max_lat + self.rms_lateral * rms_lat + self.steering_rate * rate
        if max_lat > self.stable_bound:
            cost += self.stability
        return cost


@dataclass(frozen=True)
class TuneSpec:
    """What to tune (``parameters``: gain or numeric option names), where and how long."""

    law: str
    scenarios: Sequence[str]
    parameters: Sequence[str]
    bounds: Mapping[str, tuple[float, float]]
    gains: Mapping[str, float] = field(default_factory=dict)
    options: Mapping[str, object] = field(default_factory=dict)
    plant: Mapping[str, float | int | bool] = field(default_factory=dict)
    steps: int | None = None
    transport: Transport = "sim"
    seed: int = 1
    maxiter: int = 10
    popsize: int = 8
    weights: CostWeights = field(default_factory=CostWeights)


@dataclass
class TuneResult:
    gains: dict[str, float]
    options: dict[str, object]
    cost: float
    default_cost: float
    evaluations: int
    per_scenario: dict[str, Evaluation]


def default_bounds(law: str, names: Sequence[str]) -> dict[str, tuple[float, float]]:
    """default / 4 .. default x 4 of each parameter (gains and numeric options)."""
    values = parameter_defaults(law)
    bounds = {}
    for name in names:
        value = values[name]
        bounds[name] = (value / 4.0, value * 4.0) if value > 0 else (1e-3, 1.0)
    return bounds


def parameter_defaults(law: str) -> dict[str, float]:
    """Every tunable parameter of ``law``: its gains and numeric (non-bool) options."""
    from controllers.registry import default_gains, default_options

    values: dict[str, float] = dict(default_gains(law))
    for name, value in default_options(law).items():
        if isinstance(value, int | float) and not isinstance(value, bool):
            values.setdefault(name, float(value))
    return values


def _split(law: str, values: Mapping[str, float]) -> tuple[dict[str, float], dict[str, object]]:
    from controllers.registry import default_gains, default_options

    gain_names = set(default_gains(law))
    options = default_options(law)
    gains, opts = {}, {}
    for name, value in values.items():
        if name in gain_names:
            gains[name] = float(value)
        elif isinstance(options.get(name), int) and not isinstance(options.get(name), bool):
            opts[name] = round(value)
        else:
            opts[name] = float(value)
    return gains, opts


def check_spec(spec: TuneSpec) -> None:
    """One-line CanloopErrors for unknown parameters, bad bounds, empty scenario lists."""
    if not spec.scenarios:
        raise CanloopError("tune: give at least one --scenario")
    if not spec.parameters:
        raise CanloopError("tune: nothing to tune")
    valid = parameter_defaults(spec.law)
    for name in spec.parameters:
        if name not in valid:
            raise CanloopError(f"tune: {name!r} is not a gain or numeric option of "
                               f"{spec.law!r}; valid: {', '.join(valid)}")  # fmt: skip
        low, high = spec.bounds[name]
        if not (0.0 < low < high and math.isfinite(high)):
            raise CanloopError(f"tune: bounds of {name} must be 0 < low < high, got "
                               f"{low}:{high}")  # fmt: skip
    if spec.maxiter < 0 or spec.popsize < 1:
        raise CanloopError("tune: --maxiter must be >= 0 and --popsize >= 1")


def tune(spec: TuneSpec, progress: Callable[[str], None] | None = None) -> TuneResult:
    """Run differential evolution (module docstring); deterministic for a given spec."""
    from scipy.optimize import differential_evolution

    check_spec(spec)
    names = list(spec.parameters)
    low = np.log([spec.bounds[n][0] for n in names])
    high = np.log([spec.bounds[n][1] for n in names])
    cache: dict[tuple[float, ...], tuple[float, dict[str, Evaluation]]] = {}

    def run(values: Mapping[str, float]) -> tuple[float, dict[str, Evaluation]]:
        key = tuple(float(values[n]) for n in names)
        if key not in cache:
            gains, opts = _split(spec.law, values)
            total, per = 0.0, {}
            for scenario in spec.scenarios:
                evaluation = evaluate(RunSpec(
                    scenario=scenario, law=spec.law, gains={**spec.gains, **gains},
                    options={**spec.options, **opts}, plant=dict(spec.plant),
                    transport=spec.transport, steps=spec.steps,
                ))  # fmt: skip
                if evaluation.status == "error":  # cannot start: not a property of the gains
                    raise CanloopError(f"tune: {scenario}: {evaluation.error}")
                per[scenario] = evaluation
                total += spec.weights.cost(evaluation)
            cache[key] = (total, per)
        return cache[key]

    def objective(log_values: np.ndarray) -> float:
        values = dict(zip(names, np.exp(log_values), strict=True))
        return run(values)[0]

    defaults = parameter_defaults(spec.law)
    start = {n: min(max(float(spec.gains.get(n, spec.options.get(n, defaults[n]))),
                        spec.bounds[n][0]), spec.bounds[n][1]) for n in names}  # fmt: skip
    default_cost = run(start)[0]
    x0 = np.log([start[n] for n in names])

    def callback(*_: object, **__: object) -> None:
        if progress is not None:
            best = min(cost for cost, _ in cache.values())
            progress(f"tune: {len(cache)} candidates evaluated, best cost {best:.5g}")

    result = differential_evolution(
        objective, list(zip(low, high, strict=True)), seed=spec.seed, maxiter=spec.maxiter,
        popsize=spec.popsize, polish=False, tol=0.0, workers=1, updating="deferred", x0=x0,
        callback=callback,
    )  # fmt: skip
    best_values = dict(zip(names, np.exp(result.x), strict=True))
    if default_cost <= result.fun:
        best_values = start
    cost, per = run(best_values)
    gains, opts = _split(spec.law, best_values)
    return TuneResult({**dict(spec.gains), **gains}, {**dict(spec.options), **opts}, cost,
                      default_cost, len(cache), per)  # fmt: skip
