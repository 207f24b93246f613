"""canloop.evaluate: one run as a function of its spec (shared by study and tune)."""

from __future__ import annotations

import math

import pytest

from canloop.evaluate import METRIC_NAMES, RunSpec, evaluate
from core.errors import CanloopError

STEPS = 120


def test_a_spec_gives_the_same_metrics_every_time() -> None:
    spec = RunSpec("paper", "smc", plant={"seed": 11}, steps=STEPS)
    first, second = evaluate(spec), evaluate(spec)
    assert first.status == second.status == "ok"
    assert first.metrics == second.metrics
    assert first.samples == STEPS


def test_the_can_transport_equals_the_quantized_sim_bit_for_bit() -> None:
    quantized = evaluate(RunSpec("lane_change", "lyapunov", transport="sim-quantized", steps=STEPS))
    can = evaluate(RunSpec("lane_change", "lyapunov", transport="can", steps=STEPS))
    assert quantized.status == can.status == "ok"
    assert quantized.metrics == can.metrics
    plain = evaluate(RunSpec("lane_change", "lyapunov", transport="sim", steps=STEPS))
    assert plain.metrics != quantized.metrics  # the DBC's resolutions do change the run


def test_overrides_reach_the_run() -> None:
    base = evaluate(RunSpec("paper", "lyapunov", steps=STEPS))
    seeded = evaluate(RunSpec("paper", "lyapunov", plant={"seed": 99}, steps=STEPS))
    tuned = evaluate(RunSpec("paper", "lyapunov", gains={"k3": 1.0}, steps=STEPS))
    assert seeded.metrics != base.metrics and tuned.metrics != base.metrics


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        (RunSpec("no_such_scenario", "lyapunov"), "unknown scenario"),
        (RunSpec("paper", "no_such_law"), "unknown law 'no_such_law'"),
        (RunSpec("paper", "lyapunov", gains={"k9": 1.0}), "unknown gain 'k9'"),
        (RunSpec("paper", "lyapunov", plant={"wheelbase": -1.0}), "wheelbase"),
    ],
)
def test_a_run_that_cannot_start_is_recorded_not_raised(spec: RunSpec, message: str) -> None:
    evaluation = evaluate(spec)
    assert evaluation.status == "error"
    assert message in (evaluation.error or "")
    assert all(math.isnan(evaluation.metrics[name]) for name in METRIC_NAMES)


def test_rows_hold_the_spec_every_metric_and_the_status() -> None:
    evaluation = evaluate(RunSpec("paper", "smc", gains={"P2": 2.0}, plant={"seed": 3}, steps=40))
    row = evaluation.as_row()
    assert row["scenario"] == "paper" and row["law"] == "smc" and row["transport"] == "sim"
    assert row["gain.P2"] == 2.0 and row["plant.seed"] == 3
    assert set(METRIC_NAMES) <= set(row) and row["status"] == "ok" and row["error"] == ""


def test_unknown_transport_is_refused() -> None:
    with pytest.raises(CanloopError, match="unknown transport 'udp'"):
        RunSpec("paper", "smc", transport="udp")  # type: ignore[arg-type]
