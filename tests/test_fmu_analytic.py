"""Analytic checks of the plant FMU: eq. 1 kinematics, actuator filters and limits, the
dynamic single-track model against its closed-form steady state (all noise-free)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import pytest

from fmu.plant import Plant
from fmu.python_model import PythonPlant

WHEELBASE = 1.794  # m, the FMU default (CVC car)
QUIET = {"noise_enabled": False}
# Rounding bound for positions: ~1e4 RK4 sub-steps, each adding a few ulp of O(10 m) values.
POSITION_ROUNDING = 1e-9  # m


def run(plant: Plant, steering: float, speed: float, duration: float, dt: float = 0.1) -> None:
    plant.set_command(steering, speed)
    for _ in range(round(duration / dt)):
        plant.do_step(dt)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_constant_speed_straight_line(fmu_paths: dict[int, Path], fmi_version: int) -> None:
    """Zero steering: x = x0 + v t cos(yaw0), y = y0 + v t sin(yaw0) (eq. 1)."""
    parameters = {**QUIET, "x0": 1.0, "y0": -2.0, "yaw0": 0.3, "speed0": 5.0}
    with Plant(parameters, fmi_version, fmu_paths[fmi_version]) as plant:
        run(plant, 0.0, 5.0, 10.0)
        truth = plant.truth()
    assert truth.x == pytest.approx(1.0 + 50.0 * math.cos(0.3), abs=POSITION_ROUNDING)
    assert truth.y == pytest.approx(-2.0 + 50.0 * math.sin(0.3), abs=POSITION_ROUNDING)
    assert truth.yaw == 0.3 and truth.speed == 5.0 and truth.yaw_rate == 0.0


def test_constant_steering_closes_a_circle(fmu_paths: dict[int, Path]) -> None:
    """Constant steering: circle of radius l / tan(delta) about (0, R); the speed is chosen so
    one lap takes exactly 10 s. Measured: closure 1e-11 m, radius deviation 4e-12 m (RK4's
    truncation error at h = 1 ms is below rounding); bound 1e-9 m."""
    steering = 0.2
    radius = WHEELBASE / math.tan(steering)
    speed = 2.0 * math.pi * radius / 10.0
    parameters = {**QUIET, "speed0": speed, "steering0": steering}
    worst_radius_error = 0.0
    with Plant(parameters, 2, fmu_paths[2]) as plant:
        plant.set_command(steering, speed)
        for _ in range(100):
            plant.do_step(0.1)
            truth = plant.truth()
            distance = math.hypot(truth.x, truth.y - radius)
            worst_radius_error = max(worst_radius_error, abs(distance - radius))
    assert worst_radius_error < 1e-9
    assert math.hypot(truth.x, truth.y) < 1e-9
    assert abs(truth.yaw) < 1e-11  # one full turn, wrapped back to 0
    assert truth.yaw_rate == pytest.approx(speed * math.tan(steering) / WHEELBASE, rel=1e-15)


def test_first_order_lag_step_response(fmu_paths: dict[int, Path]) -> None:
    """Unsaturated step: delta(t) = u (1 - exp(-t/tau)), v(t) = u (1 - exp(-t/tau)).
    The actuators are solved exactly, so only rounding remains (bound 1e-12)."""
    parameters = {**QUIET, "tau_steering": 0.1, "steering_rate_max": 100.0,
                  "tau_speed": 0.5, "accel_max": 100.0}  # fmt: skip
    with Plant(parameters, 2, fmu_paths[2]) as plant:
        plant.set_command(0.1, 2.0)
        for k in range(1, 101):
            plant.do_step(0.01)
            t = 0.01 * k
            out = plant.outputs()
            assert out["steering_angle"] == pytest.approx(0.1 * (1 - math.exp(-t / 0.1)), abs=1e-12)
            assert out["speed_true"] == pytest.approx(2.0 * (1 - math.exp(-t / 0.5)), abs=1e-12)
            assert out["accel"] == pytest.approx(2.0 / 0.5 * math.exp(-t / 0.5), abs=1e-10)


def test_steering_rate_limit_then_exponential(fmu_paths: dict[int, Path]) -> None:
    """Step of 0.4 rad, tau 0.1 s, rate limit 1 rad/s: the filter asks for 4 rad/s, so
    delta = t until the error is tau * rate = 0.1 rad (t = 0.3 s), then exponential."""
    with Plant(QUIET, 2, fmu_paths[2]) as plant:
        plant.set_command(0.4, 0.0)
        previous = 0.0
        for k in range(1, 101):
            plant.do_step(0.01)
            t = 0.01 * k
            steering = plant.outputs()["steering_angle"]
            expected = t if t <= 0.3 else 0.4 - 0.1 * math.exp(-(t - 0.3) / 0.1)
            assert steering == pytest.approx(expected, abs=1e-12)
            assert steering - previous <= 1.0 * 0.01 + 1e-15  # never faster than the limit
            previous = steering


def test_steering_and_speed_saturation(fmu_paths: dict[int, Path]) -> None:
    """Commands beyond the limits: |delta| <= 25 deg, 0 <= v <= 25 m/s, |dv/dt| bounded."""
    steering_max = math.radians(25.0)
    with Plant(QUIET, 2, fmu_paths[2]) as plant:
        plant.set_command(1.0, 40.0)
        speeds = []
        for _ in range(150):
            plant.do_step(0.1)
            out = plant.outputs()
            assert abs(out["steering_angle"]) <= steering_max
            assert out["speed_true"] <= 25.0
            speeds.append(out["speed_true"])
        # exponential approach: u - e * decay leaves a few ulp
        assert out["steering_angle"] == pytest.approx(steering_max, abs=1e-13)
        assert speeds[-1] == pytest.approx(25.0, abs=1e-12)
        # accel_max = 3 m/s2: linear ramp while the filter is saturated (v(1 s) = 3 m/s)
        assert speeds[9] == pytest.approx(3.0, abs=1e-12)
        assert max(b - a for a, b in itertools.pairwise(speeds)) <= 0.3 + 1e-12
        run(plant, -1.0, -5.0, 6.0)  # decel_max = 6 m/s2; speed_min = 0 (no reversing)
        out = plant.outputs()
        assert 0.0 <= out["speed_true"] < 1e-8  # exponential tail after the decel ramp
        assert out["steering_angle"] == pytest.approx(-steering_max, abs=1e-13)


def test_deceleration_limit(fmu_paths: dict[int, Path]) -> None:
    """From 20 m/s to 0: v = 20 - 6 t while saturated (until v = tau * 6 = 0.6 m/s)."""
    with Plant({**QUIET, "speed0": 20.0}, 2, fmu_paths[2]) as plant:
        run(plant, 0.0, 0.0, 2.0)
        assert plant.truth().speed == pytest.approx(8.0, abs=1e-12)
        assert plant.outputs()["accel"] == pytest.approx(-6.0, abs=1e-12)


def test_zero_time_constant_passes_through_with_rate_limits(fmu_paths: dict[int, Path]) -> None:
    """tau = 0: no lag, the state moves at the rate limit straight to the command."""
    parameters = {**QUIET, "tau_steering": 0.0, "tau_speed": 0.0}
    with Plant(parameters, 2, fmu_paths[2]) as plant:
        plant.set_command(0.2, 5.0)
        for k in range(1, 31):
            plant.do_step(0.05)
            t = 0.05 * k
            out = plant.outputs()
            assert out["steering_angle"] == pytest.approx(min(t, 0.2), abs=1e-12)
            assert out["speed_true"] == pytest.approx(min(3.0 * t, 5.0), abs=1e-12)


def test_communication_step_need_not_be_a_multiple(fmu_paths: dict[int, Path]) -> None:
    """0.0375 s steps (37 sub-steps + a 0.5 ms one) and 0.1 s steps reach the same state at
    t = 3 s: the actuators are exact, RK4's error at these step sizes is ~1e-13 m."""
    final = {}
    for dt in (0.1, 0.0375):
        with Plant(QUIET, 2, fmu_paths[2]) as plant:
            run(plant, 0.3, 6.0, 1.5, dt)
            run(plant, -0.2, 4.0, 1.5, dt)
            final[dt] = plant.truth()
    assert final[0.0375].x == pytest.approx(final[0.1].x, abs=1e-9)
    assert final[0.0375].y == pytest.approx(final[0.1].y, abs=1e-9)
    assert final[0.0375].yaw == pytest.approx(final[0.1].yaw, abs=1e-11)


def test_python_plant_matches_the_fmu(fmu_paths: dict[int, Path]) -> None:
    """PythonPlant (same equations, libm trig at every stage) agrees with the FMU to
    rounding over 20 s of steering and speed changes (bound 1e-8 m)."""
    commands = [(0.3, 5.0), (-0.45, 8.0), (0.1, 2.0), (0.0, 0.0)]
    python_plant = PythonPlant({"yaw0": 0.5})
    with Plant({**QUIET, "yaw0": 0.5}, 2, fmu_paths[2]) as plant:
        for steering, speed in commands:
            python_plant.set_command(steering, speed)
            plant.set_command(steering, speed)
            for _ in range(50):
                python_plant.do_step(0.1)
                plant.do_step(0.1)
            fmu_pose, python_pose = plant.truth(), python_plant.truth()
            assert fmu_pose.x == pytest.approx(python_pose.x, abs=1e-8)
            assert fmu_pose.y == pytest.approx(python_pose.y, abs=1e-8)
            assert fmu_pose.yaw == pytest.approx(python_pose.yaw, abs=1e-10)
            assert fmu_pose.speed == pytest.approx(python_pose.speed, abs=1e-12)
            assert fmu_pose.steering_angle == pytest.approx(python_pose.steering_angle, abs=1e-12)


# --- dynamic single-track model (model = 1) ---------------------------------------------------

MASS, IZ, A, B, CF, CR = 683.0, 561.0, 0.758, 1.036, 24000.0, 21000.0  # NOTES.md defaults
UNDERSTEER_GRADIENT = MASS / WHEELBASE * (B / CF - A / CR)  # s2/m, linear single-track


def steady_yaw_rate(model: int, speed: float, steering: float, fmu_path: Path) -> float:
    parameters = {**QUIET, "vehicle_model": model, "speed0": speed, "steering0": steering}
    with Plant(parameters, 2, fmu_path) as plant:
        run(plant, steering, speed, 10.0)  # slowest mode at 14 m/s decays at ~5 1/s
        return plant.truth().yaw_rate


@pytest.mark.parametrize("speed", [3.5, 7.0, 14.0])
def test_dynamic_steady_state_matches_understeer_formula(
    fmu_paths: dict[int, Path], speed: float
) -> None:
    """Linear single-track steady state: r = v delta / (l + K v^2), K = m/l (b/Cf - a/Cr);
    above blend_speed_high the FMU is purely dynamic. Converged to 1e-9 relative."""
    steering = 0.02
    yaw_rate = steady_yaw_rate(1, speed, steering, fmu_paths[2])
    expected = speed * steering / (WHEELBASE + UNDERSTEER_GRADIENT * speed**2)
    assert yaw_rate == pytest.approx(expected, rel=1e-9)


def test_dynamic_approaches_kinematic_at_low_lateral_acceleration(
    fmu_paths: dict[int, Path],
) -> None:
    """On the same steering the dynamic/kinematic yaw-rate gap is K v^2 / (l + K v^2): it
    vanishes like v^2, i.e. with the lateral acceleration. Tolerance 2e-4: the kinematic
    model uses tan(delta), the linear tyres delta (1 - delta/tan(delta) = 1.3e-4 here)."""
    steering = 0.02
    gaps = []
    for speed in (3.5, 7.0, 14.0):
        dynamic = steady_yaw_rate(1, speed, steering, fmu_paths[2])
        kinematic = steady_yaw_rate(0, speed, steering, fmu_paths[2])
        gap = 1.0 - dynamic / kinematic
        understeer = UNDERSTEER_GRADIENT * speed**2
        assert gap == pytest.approx(understeer / (WHEELBASE + understeer), abs=2e-4)
        gaps.append(gap)
    assert gaps[0] < 0.02  # 3.5 m/s, a_y = 0.14 m/s2: within 2 % of kinematic
    assert gaps[0] < gaps[1] < gaps[2]


def test_dynamic_model_below_blend_speed_is_the_kinematic_model(fmu_paths: dict[int, Path]) -> None:
    """Below blend_speed_low (1 m/s) the blend factor is 0: bit-identical pose."""
    poses = []
    for model in (0, 1):
        with Plant({**QUIET, "vehicle_model": model}, 2, fmu_paths[2]) as plant:
            run(plant, 0.3, 0.8, 10.0)
            poses.append(plant.truth())
    assert poses[0] == poses[1]


def test_dynamic_model_is_well_behaved_down_to_standstill(fmu_paths: dict[int, Path]) -> None:
    """Braking from 15 m/s to rest while steering, then standing with full lock: finite
    outputs, zero yaw rate and lateral velocity at rest, no motion while stopped."""
    parameters = {**QUIET, "vehicle_model": 1, "speed0": 15.0}
    with Plant(parameters, 2, fmu_paths[2]) as plant:
        plant.set_command(0.1, 0.0)
        for _ in range(60):
            plant.do_step(0.1)
            assert all(math.isfinite(value) for value in plant.outputs().values())
        stopped = plant.outputs()
        # the speed filter approaches 0 exponentially after the decel-limited phase
        assert 0.0 <= stopped["speed_true"] < 1e-12
        assert abs(stopped["yaw_rate_true"]) < 1e-12
        assert stopped["lateral_velocity"] == 0.0  # blend factor 0 below blend_speed_low
        run(plant, 0.43, 0.0, 5.0)
        still = plant.outputs()
        moved = math.hypot(still["x_true"] - stopped["x_true"], still["y_true"] - stopped["y_true"])
        assert moved < 1e-11
