"""One run of the bench as a pure function of its description: the evaluation that
``canloop study`` maps over its cells and ``canloop tune`` calls for every candidate gain set.

    spec = RunSpec(scenario="paper", law="smc", gains={"P2": 2.0}, plant={"seed": 7})
    evaluation = evaluate(spec)        # never raises for a failing run: status + error
    evaluation.metrics["max_lateral_error"]

Transports: ``sim`` (in-process), ``sim-quantized`` (in-process through the DBC's
resolutions, equal bit for bit to a CAN run) and ``can`` (lockstep over python-can's
in-process ``virtual`` bus, the bus log in a temporary folder that is removed afterwards).
The result depends on the spec alone, never on which process or machine runs it.
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

from core.errors import CanloopError
from core.loop import PlantLike, RunAbortedError, RunResult
from core.metrics import RunMetrics

Transport = Literal["sim", "sim-quantized", "can"]
TRANSPORTS: tuple[str, ...] = ("sim", "sim-quantized", "can")

#: Status of an evaluation: every sample ran / the run stopped on an error / it could not start.
Status = Literal["ok", "failed", "error"]

METRIC_NAMES: tuple[str, ...] = tuple(RunMetrics.__dataclass_fields__)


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

    def __post_init__(self) -> None:
        if self.transport not in TRANSPORTS:
            raise CanloopError(
                f"unknown transport {self.transport!r} (choose one of {', '.join(TRANSPORTS)})"
            )


@dataclass
class Evaluation:
    """Outcome of one run: its metrics (NaN when it could not start), status and wall time."""

    spec: RunSpec
    status: Status
    metrics: dict[str, float]
    error: str | None
    wall_time: float
    samples: int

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
        row.update(self.metrics)
        row.update(status=self.status, error=self.error or "", wall_time=self.wall_time)
        return row


def _nan_metrics() -> dict[str, float]:
    return {name: math.nan for name in METRIC_NAMES}


def _one_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__


def run_spec(
    spec: RunSpec,
    *,
    plant_factory: Callable[[dict[str, float | int | bool]], PlantLike] | None = None,
) -> RunResult:
    """Run ``spec`` and return the full result (raises like ``canloop sim``/``run`` do)."""
    from canloop.scenarios import load_scenario

    scenario = load_scenario(spec.scenario)
    common = dict(
        gains=dict(spec.gains), options=dict(spec.options), plant_overrides=dict(spec.plant),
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
    plant_factory: Callable[[dict[str, float | int | bool]], PlantLike] | None = None,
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
        return Evaluation(spec, "failed", metrics, _one_line(aborted),
                          time.perf_counter() - start, samples)  # fmt: skip
    except (CanloopError, ValueError, OSError) as error:
        return Evaluation(spec, "error", _nan_metrics(), _one_line(error),
                          time.perf_counter() - start, 0)  # fmt: skip
    metrics = asdict(result.metrics)
    status: Status = "ok" if result.completed else "failed"
    error = None if result.completed else "interrupted"
    return Evaluation(spec, status, metrics, error, time.perf_counter() - start,
                      int(result.metrics.samples))  # fmt: skip
