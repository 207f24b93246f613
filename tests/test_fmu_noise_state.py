"""Seeded noise (statistics, reproducibility) and FMU state handling of the plant FMU."""

from __future__ import annotations

import math
from pathlib import Path

import fmpy
import numpy as np
import pytest

from fmu.plant import Plant
from fmu.variables import OUTPUTS

NOISY_MANEUVER = [(0.3, 5.0), (-0.2, 8.0)]
SENSOR_CHANNELS = {"x": "noise_x", "y": "noise_y", "yaw": "noise_yaw", "speed": "noise_speed",
                   "yaw_rate": "noise_yaw_rate"}  # fmt: skip


def trajectory(plant: Plant, steps: int = 40) -> list[tuple[float, ...]]:
    rows = []
    for k in range(steps):
        steering, speed = NOISY_MANEUVER[(k // 20) % 2]
        plant.set_command(steering, speed)
        plant.do_step(0.1)
        rows.append(tuple(plant.outputs().values()))
    return rows


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_same_seed_is_bit_identical_different_seed_differs(
    fmu_paths: dict[int, Path], fmi_version: int
) -> None:
    path = fmu_paths[fmi_version]
    with Plant({"seed": 11}, fmi_version, path) as a, Plant({"seed": 11}, fmi_version, path) as b:
        assert trajectory(a) == trajectory(b)
    with Plant({"seed": 11}, fmi_version, path) as a, Plant({"seed": 12}, fmi_version, path) as b:
        first, second = trajectory(a), trajectory(b)
    assert all(x != y for x, y in zip(first, second, strict=True))


def test_fmi2_and_fmi3_give_identical_trajectories(fmu_paths: dict[int, Path]) -> None:
    for model in (0, 1):
        parameters = {"seed": 5, "vehicle_model": model, "speed0": 4.0}
        with Plant(parameters, 2, fmu_paths[2]) as a, Plant(parameters, 3, fmu_paths[3]) as b:
            assert trajectory(a) == trajectory(b)


def test_noise_off_or_zero_std_gives_true_outputs(fmu_paths: dict[int, Path]) -> None:
    zero = {name: 0.0 for name in SENSOR_CHANNELS.values()}
    for parameters in ({"noise_enabled": False}, zero):
        with Plant(parameters, 2, fmu_paths[2]) as plant:
            for row in trajectory(plant, 30):
                out = dict(zip(OUTPUTS, row, strict=True))
                for name in SENSOR_CHANNELS:
                    assert out[name] == out[f"{name}_true"]


def test_sensor_noise_statistics(fmu_paths: dict[int, Path]) -> None:
    """20000 samples per channel at standstill: sample std within 3 % of the parameter (the
    estimator's relative std is 1/sqrt(2n) = 0.5 %), mean within 4 sigma/sqrt(n), channels
    uncorrelated (|rho| < 4/sqrt(n)), Kolmogorov-Smirnov distance to N(0,1) below the 1 %
    critical value 1.63/sqrt(n)."""
    stds = {"noise_x": 0.01, "noise_y": 0.02, "noise_yaw": 0.001, "noise_speed": 0.05,
            "noise_yaw_rate": 0.003}  # fmt: skip
    silent_process = {"process_noise_xy": 0.0, "process_noise_yaw": 0.0,
                      "process_noise_speed": 0.0}  # fmt: skip
    n = 20000
    samples = {name: np.empty(n) for name in SENSOR_CHANNELS}
    parameters = {**stds, **silent_process, "integration_step": 0.1, "seed": 3}
    with Plant(parameters, 2, fmu_paths[2]) as plant:
        for k in range(n):
            plant.do_step(0.1)
            out = plant.outputs()
            for name in SENSOR_CHANNELS:
                samples[name][k] = out[name] - out[f"{name}_true"]
    normalized = {name: samples[name] / stds[SENSOR_CHANNELS[name]] for name in SENSOR_CHANNELS}
    erf = np.vectorize(math.erf)
    for name, z in normalized.items():
        assert np.std(z) == pytest.approx(1.0, rel=0.03), name
        assert abs(np.mean(z)) < 4.0 / math.sqrt(n), name
        ordered = np.sort(z)
        cdf = 0.5 * (1.0 + erf(ordered / math.sqrt(2.0)))
        ranks = np.arange(1, n + 1) / n
        ks = max(np.max(ranks - cdf), np.max(cdf - (ranks - 1.0 / n)))
        assert ks < 1.63 / math.sqrt(n), name
    assert abs(np.corrcoef(normalized["x"], normalized["y"])[0, 1]) < 4.0 / math.sqrt(n)


def test_process_noise_is_a_wiener_increment(fmu_paths: dict[int, Path]) -> None:
    """At standstill (no speed noise) x_true and yaw_true random-walk with increments of std
    sigma * sqrt(0.1 s) per communication step (100 sub-steps); 5000 increments: 4 %."""
    sigma_xy, sigma_yaw, n = 0.01, 0.002, 5000
    parameters = {"process_noise_xy": sigma_xy, "process_noise_yaw": sigma_yaw,
                  "process_noise_speed": 0.0, "seed": 9}  # fmt: skip
    x, yaw = np.empty(n + 1), np.empty(n + 1)
    with Plant(parameters, 2, fmu_paths[2]) as plant:
        x[0], yaw[0] = plant.truth().x, plant.truth().yaw
        for k in range(1, n + 1):
            plant.do_step(0.1)
            truth = plant.truth()
            x[k], yaw[k] = truth.x, truth.yaw
    assert np.std(np.diff(x)) == pytest.approx(sigma_xy * math.sqrt(0.1), rel=0.04)
    assert np.std(np.diff(yaw)) == pytest.approx(sigma_yaw * math.sqrt(0.1), rel=0.04)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_restored_state_reproduces_the_continuation(
    fmu_paths: dict[int, Path], fmi_version: int
) -> None:
    """get/set FMU state and serialize/deserialize (PRNG included): bit-for-bit replay."""
    parameters = {"seed": 21, "vehicle_model": 1, "speed0": 6.0}
    with Plant(parameters, fmi_version, fmu_paths[fmi_version]) as plant:
        trajectory(plant, 15)
        saved, serialized, saved_time = plant.get_state(), plant.serialize_state(), plant.time
        original = trajectory(plant, 25)
        plant.set_state(saved)
        assert plant.time == saved_time
        assert trajectory(plant, 25) == original
        plant.deserialize_state(serialized)
        assert trajectory(plant, 25) == original
    with Plant(parameters, fmi_version, fmu_paths[fmi_version]) as other:
        other.deserialize_state(serialized)  # into a fresh instance
        assert other.time == saved_time
        assert trajectory(other, 25) == original


def test_reset_restarts_the_same_run(fmu_paths: dict[int, Path]) -> None:
    with Plant({"seed": 4, "x0": 3.0}, 2, fmu_paths[2]) as plant:
        first = trajectory(plant, 20)
        plant.reset()
        assert plant.time == 0.0 and plant.truth().x == 3.0
        assert trajectory(plant, 20) == first


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmpy_simulate_fmu_matches_plant(fmu_paths: dict[int, Path], fmi_version: int) -> None:
    start = {"steering_cmd": 0.2, "speed_cmd": 4.0, "seed": 8}
    result = fmpy.simulate_fmu(
        str(fmu_paths[fmi_version]), stop_time=3.0, step_size=0.1, output_interval=0.1,
        start_values=start, output=list(OUTPUTS),
    )  # fmt: skip
    with Plant({"seed": 8}, fmi_version, fmu_paths[fmi_version]) as plant:
        plant.set_command(0.2, 4.0)
        for _ in range(30):
            plant.do_step(0.1)
        out = plant.outputs()
    assert result["time"][-1] == pytest.approx(3.0)
    assert [result[name][-1] for name in OUTPUTS] == [out[name] for name in OUTPUTS]


@pytest.mark.parametrize("vehicle_model", [0, 1])
def test_same_seed_gives_the_same_trajectory_for_any_communication_step(
    fmu_paths: dict[int, Path], vehicle_model: int
) -> None:
    """Counter-based noise: every sample is keyed to (seed, sub-step index, channel), so
    communication steps of 0.1, 0.05 and 0.01 s (whole numbers of the 1 ms integration step)
    give the same true trajectory and the same measurements at the common times 0.1 j s. Not
    bit for bit: cos/sin/tan are re-evaluated by libm at each communication point and carried
    by rotation in between, so the trajectories differ by rounding (measured <= 4e-15); the
    tolerance 1e-9 is a million times below the noise (1 mm), which a step-dependent
    generator would change completely."""
    parameters = {"seed": 23, "vehicle_model": vehicle_model, "speed0": 4.0,
                  "process_noise_xy": 0.01, "process_noise_yaw": 0.01}  # fmt: skip
    runs = {}
    for step, per_tenth in ((0.1, 1), (0.05, 2), (0.01, 10)):
        rows = []
        with Plant(parameters, 2, fmu_paths[2]) as plant:
            for j in range(40):
                plant.set_command(*NOISY_MANEUVER[(j // 20) % 2])
                for _ in range(per_tenth):
                    plant.do_step(step)
                rows.append(plant.outputs())
        runs[step] = rows
    for step in (0.05, 0.01):
        for j, (coarse, fine) in enumerate(zip(runs[0.1], runs[step], strict=True)):
            for name in OUTPUTS:
                assert fine[name] == pytest.approx(coarse[name], abs=1e-9), (step, j, name)
    reference = runs[0.1][-1]
    assert abs(reference["x"] - reference["x_true"]) > 1e-6  # the noise is on
