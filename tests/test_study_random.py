"""The `random` scenario family and the plant variants of RunSpec (command delay, noise and
parameter scales)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from canloop.evaluate import DelayedPlant, RunSpec, evaluate
from canloop.scenarios import load_scenario
from core.errors import CanloopError
from core.scenario import RandomPathBounds, generate_path, random_name
from core.types import VehiclePose


@pytest.mark.parametrize("seed", range(0, 40, 3))
def test_random_paths_respect_their_bounds(seed: int) -> None:
    bounds = RandomPathBounds()
    scenario = load_scenario(f"random:{seed}")
    reference = scenario.build_reference()
    moving = reference.speed > 0.1
    curvature = np.abs(reference.yaw_rate[moving] / reference.speed[moving])
    assert curvature.max() <= 1.0 / bounds.min_radius + 1e-6
    assert bounds.min_speed - 1e-9 <= reference.speed.max() <= bounds.max_speed + 1e-9
    assert bounds.duration <= reference.duration <= 2.0 * bounds.duration
    assert reference.speed[0] == 0.0 and reference.speed[-1] <= 1.5 * scenario.ts  # to rest
    assert scenario.plant["seed"] == seed and scenario.plant["vehicle_model"] == 0


def test_random_names_are_deterministic_and_bounds_apply() -> None:
    first, again = generate_path(5), generate_path(5)
    assert first == again and generate_path(6) != first
    wide = RandomPathBounds(min_radius=40.0, max_radius=60.0, min_speed=5.0, max_speed=6.0)
    name = random_name(5, wide)
    assert name == "random:5,min_radius=40,max_radius=60,min_speed=5,max_speed=6"
    reference = load_scenario(name).build_reference()
    moving = reference.speed > 0.1
    assert np.max(np.abs(reference.yaw_rate[moving] / reference.speed[moving])) <= 1 / 40 + 1e-6
    assert 5.0 <= reference.speed.max() <= 6.0
    text = load_scenario("random:5").source_text
    assert text is not None and text == load_scenario("random:5").source_text


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("random:", "integer SEED"),
        ("random:-1", "SEED must be >= 0"),
        ("random:3,speed=2", "unknown bound 'speed'"),
        ("random:3,max_speed=x", "max_speed: not a number"),
        ("random:3,min_speed=4", "min_speed: must be <= max_speed"),
        ("random:3,max_turn=175", "max_turn: must be < 170"),
    ],
)
def test_bad_random_names_are_one_line_errors(name: str, message: str) -> None:
    with pytest.raises(CanloopError, match=message):
        load_scenario(name)


class _Recorder:
    """A plant that records the commands it applies."""

    def __init__(self) -> None:
        self.applied: list[tuple[float, float]] = []

    def set_command(self, steering_angle: float, speed: float) -> None:
        self.applied.append((steering_angle, speed))

    def do_step(self, dt: float) -> None:
        pass

    def measurement(self) -> VehiclePose:
        return VehiclePose(0.0, 0.0, 0.0, 0.0)

    def truth(self) -> VehiclePose:
        return VehiclePose(0.0, 0.0, 0.0, 0.0)


def test_delayed_plant_applies_each_command_k_samples_late() -> None:
    inner = _Recorder()
    plant = DelayedPlant(inner, 2, (0.0, 1.5))
    for k in range(5):
        plant.set_command(0.1 * k, float(k))
    assert inner.applied == [(0.0, 1.5), (0.0, 1.5), (0.0, 0.0), (0.1, 1.0), (0.2, 2.0)]


def test_command_delay_noise_and_scale_change_the_run() -> None:
    base = RunSpec("paper", "smc", steps=150)
    plain = evaluate(base)
    delayed = evaluate(RunSpec("paper", "smc", steps=150, command_delay=3))
    quiet = evaluate(RunSpec("paper", "smc", steps=150, noise_scale=0.0))
    again = evaluate(RunSpec("paper", "smc", steps=150, noise_scale=0.0))
    longer = evaluate(RunSpec("paper", "smc", steps=150, plant_scale={"wheelbase": 1.2}))
    for evaluation in (plain, delayed, quiet, longer):
        assert evaluation.status == "ok", evaluation.error
    assert delayed.metrics["max_longitudinal_error"] > plain.metrics["max_longitudinal_error"]
    assert quiet.metrics == again.metrics != plain.metrics
    assert longer.metrics != plain.metrics
    row = delayed.as_row()
    assert row["command_delay"] == 3 and row["noise_scale"] == 1.0
    assert math.isclose(row["ref_max_speed"], 3.0)
    with pytest.raises(CanloopError, match="command_delay"):
        RunSpec("paper", "smc", command_delay=-1)
    bad = evaluate(RunSpec("paper", "smc", plant_scale={"vehicle_model": 2.0}))
    assert bad.status == "error" and "not a real FMU parameter" in (bad.error or "")
