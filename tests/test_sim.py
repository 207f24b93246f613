"""Closed loop without CAN (canloop.sim) on the plant FMU: the paper's acceptance figures,
convergence, determinism, quantization and interruption."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from canloop.scenarios import load_scenario
from canloop.sim import RunResult, run_closed_loop
from fmu.plant import Plant


@pytest.fixture(scope="module")
def paper_runs() -> dict[str, RunResult]:
    scenario = load_scenario("paper")
    return {law: run_closed_loop(scenario, law) for law in ("lyapunov", "smc")}


def test_paper_lyapunov_within_the_papers_5_cm(paper_runs: dict[str, RunResult]) -> None:
    run = paper_runs["lyapunov"]
    assert run.completed and run.metrics.samples == len(run.scenario.build_reference())
    # Paper, Section IV.A: "the maximum value reached when the car arrives to a curve is 5 cm".
    assert run.metrics.max_lateral_error <= 0.05
    assert run.metrics.max_heading_error <= math.radians(2.0)


def test_paper_smc_default_reading_is_stable(paper_runs: dict[str, RunResult]) -> None:
    run = paper_runs["smc"]
    assert run.completed
    assert run.metrics.max_lateral_error <= 0.05
    assert run.metrics.max_longitudinal_error <= 0.10
    assert np.all(np.isfinite(run.columns["steering_cmd"]))
    assert run.metrics.max_steering <= math.radians(25.0) + 1e-9


def test_paper_claim_lyapunov_steers_more_smoothly(paper_runs: dict[str, RunResult]) -> None:
    # Paper, Section IV.C: "the steering angle control action of the Lyapunov technique is
    # smoother". Measured here with the default SMC (sign switching, printed eq. 24 reading).
    lyapunov, smc = paper_runs["lyapunov"].metrics, paper_runs["smc"].metrics
    assert lyapunov.rms_steering_rate < smc.rms_steering_rate
    assert lyapunov.chattering_index < smc.chattering_index


@pytest.mark.parametrize("law", ["lyapunov", "smc"])
def test_convergence_from_1_m_and_20_deg_offset(law: str) -> None:
    scenario = load_scenario("paper_offset")
    offset = scenario.initial_offset
    assert offset.lateral == 1.0 and offset.heading == pytest.approx(math.radians(20.0))
    run = run_closed_loop(scenario, law, steps=300)
    lateral = run.columns["lateral_error"]
    assert abs(lateral[0]) == pytest.approx(1.0, abs=1e-6)
    # Inside 5 cm / 2 deg within 15 s of the 30 s window, and staying there.
    assert run.metrics.time_to_converge <= 15.0
    assert np.max(np.abs(lateral[-100:])) <= 0.05


def test_same_seed_same_run_other_seed_other_run() -> None:
    scenario = load_scenario("paper")
    a = run_closed_loop(scenario, "smc", steps=200)
    b = run_closed_loop(scenario, "smc", steps=200)
    c = run_closed_loop(scenario, "smc", steps=200, plant_overrides={"seed": 2})
    for name in a.columns:
        np.testing.assert_array_equal(a.columns[name], b.columns[name], err_msg=name)
    assert not np.array_equal(a.columns["x_meas"], c.columns["x_meas"])


def test_fmi2_and_fmi3_close_the_same_loop() -> None:
    scenario = load_scenario("paper")
    a = run_closed_loop(scenario, "lyapunov", steps=200, fmi_version=2)
    b = run_closed_loop(scenario, "lyapunov", steps=200, fmi_version=3)
    for name in a.columns:
        np.testing.assert_array_equal(a.columns[name], b.columns[name], err_msg=name)


def test_quantized_run_carries_dbc_resolutions() -> None:
    scenario = load_scenario("paper")
    raw = run_closed_loop(scenario, "lyapunov", steps=200)
    quantized = run_closed_loop(scenario, "lyapunov", steps=200, quantize=True)
    # Position on the bus has 1 mm resolution: every measured x is a multiple of 1 mm.
    x = quantized.columns["x_meas"]
    np.testing.assert_allclose(x * 1000.0, np.round(x * 1000.0), atol=1e-6)
    assert not np.array_equal(raw.columns["x_meas"], x)
    # ... and the quantization is far below the tracking errors (< 1 mm difference).
    diff = np.abs(raw.columns["lateral_error"] - quantized.columns["lateral_error"])
    assert np.max(diff) < 1e-3


def test_interrupt_keeps_every_recorded_sample() -> None:
    scenario = load_scenario("paper")

    class InterruptedPlant(Plant):
        steps = 0

        def do_step(self, dt: float) -> None:
            InterruptedPlant.steps += 1
            if InterruptedPlant.steps == 50:
                raise KeyboardInterrupt
            super().do_step(dt)

    run = run_closed_loop(scenario, "lyapunov", plant_factory=lambda p: InterruptedPlant(p))
    assert not run.completed
    assert run.metrics.samples == 50
    assert np.all(np.isfinite(run.columns["x_true"]))


def test_bad_gain_names_are_rejected() -> None:
    scenario = load_scenario("paper")
    with pytest.raises(ValueError, match="k9"):
        run_closed_loop(scenario, "lyapunov", gains={"k9": 1.0}, steps=5)


def test_scenario_copy_is_not_mutated_by_overrides() -> None:
    scenario = load_scenario("paper")
    before = dataclasses.replace(scenario).plant.copy()
    run_closed_loop(scenario, "lyapunov", plant_overrides={"seed": 7}, steps=3)
    assert scenario.plant == before


def test_lyapunov_limit_cycles_under_a_1_rad_s_steering_rate_limit() -> None:
    """A finding, pinned: the paper's Lyapunov gains need fast steering to recover from a
    1 m / 20 deg offset; behind the FMU's default 1 rad/s rate limit they limit-cycle (the
    SMC still converges)."""
    scenario = load_scenario("paper_offset")
    limited = {"steering_rate_max": 1.0}
    lyapunov = run_closed_loop(scenario, "lyapunov", steps=400, plant_overrides=limited)
    smc = run_closed_loop(scenario, "smc", steps=400, plant_overrides=limited)
    assert math.isnan(lyapunov.metrics.time_to_converge)
    assert np.max(np.abs(lyapunov.columns["lateral_error"][-100:])) > 0.3
    assert smc.metrics.time_to_converge <= 15.0


def test_a_plant_error_mid_run_keeps_the_recorded_samples() -> None:
    from canloop.sim import RunAbortedError
    from fmu.plant import PlantError

    class FailingPlant(Plant):
        steps = 0

        def do_step(self, dt: float) -> None:
            FailingPlant.steps += 1
            if FailingPlant.steps == 30:
                raise PlantError("doStep failed: [error] simulated solver failure")
            super().do_step(dt)

    with pytest.raises(RunAbortedError, match="after 30 samples: doStep failed") as caught:
        run_closed_loop(load_scenario("paper"), "smc", plant_factory=lambda p: FailingPlant(p))
    result = caught.value.result
    assert isinstance(result, RunResult) and not result.completed
    assert result.metrics.samples == 30
    assert result.meta["error"].startswith("PlantError: doStep failed")
