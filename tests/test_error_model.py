"""Error models (eqs. 3-5) against finite differences of exact kinematic trajectories."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from core.error_model import (
    TrackingError,
    real_frame_error_rates,
    real_frame_errors,
    real_to_reference_frame,
    reference_frame_error_rates,
    reference_frame_errors,
    reference_to_real_frame,
    wrap_angle,
)
from core.types import ReferenceSample, VehiclePose

# Central differences with h = 1e-5 s: truncation ~h^2/6 |f'''| ~ 1e-10 and rounding
# ~eps |f| / h ~ 1e-10 for |f| ~ 10 m, so 1e-7 is a safe bound that still catches any wrong term
# (every term of the models is O(0.1..10) at the chosen states).
FD_STEP = 1e-5
FD_TOL = 1e-7


def arc(x0: float, y0: float, yaw0: float, v0: float, accel: float, omega: float):
    """Exact solution of x' = v cos(yaw), y' = v sin(yaw), yaw' = omega, v' = accel (omega != 0)."""

    def state(t: float) -> tuple[float, float, float, float, float]:
        def antiderivative(s: float) -> tuple[float, float]:
            v = v0 + accel * s
            angle = yaw0 + omega * s
            fx = v * math.sin(angle) / omega + accel * math.cos(angle) / omega**2
            fy = -v * math.cos(angle) / omega + accel * math.sin(angle) / omega**2
            return fx, fy

        fx1, fy1 = antiderivative(t)
        fx0, fy0 = antiderivative(0.0)
        return x0 + fx1 - fx0, y0 + fy1 - fy0, yaw0 + omega * t, v0 + accel * t, omega

    return state


REAL_CAR = arc(1.3, -0.7, 0.4, 2.2, 0.6, 0.35)
VIRTUAL_CAR = arc(0.0, 0.0, 0.1, 2.6, -0.4, -0.2)
SAMPLE_TIMES = (0.0, 0.8, 2.5, 4.0)


def _pose(t: float) -> VehiclePose:
    x, y, yaw, v, omega = REAL_CAR(t)
    return VehiclePose(x, y, yaw, v, omega)


def _reference(t: float) -> ReferenceSample:
    x, y, yaw, v, omega = VIRTUAL_CAR(t)
    return ReferenceSample(x, y, yaw, v, omega)


def _values(error: TrackingError) -> tuple[float, float, float]:
    return error.xe, error.ye, error.theta_e


def _central_difference(errors_of, t: float) -> tuple[float, float, float]:
    ahead = errors_of(_pose(t + FD_STEP), _reference(t + FD_STEP))
    behind = errors_of(_pose(t - FD_STEP), _reference(t - FD_STEP))
    return (
        (ahead.xe - behind.xe) / (2 * FD_STEP),
        (ahead.ye - behind.ye) / (2 * FD_STEP),
        wrap_angle(ahead.theta_e - behind.theta_e) / (2 * FD_STEP),
    )


@pytest.mark.parametrize("t", SAMPLE_TIMES)
def test_reference_frame_rates_match_finite_differences(t: float) -> None:
    pose, ref = _pose(t), _reference(t)
    rates = reference_frame_error_rates(
        reference_frame_errors(pose, ref), pose.speed, pose.yaw_rate, ref.speed, ref.yaw_rate
    )
    numeric = _central_difference(reference_frame_errors, t)
    assert (rates.xe_dot, rates.ye_dot, rates.theta_e_dot) == pytest.approx(numeric, abs=FD_TOL)


@pytest.mark.parametrize("t", SAMPLE_TIMES)
def test_real_frame_rates_match_finite_differences(t: float) -> None:
    pose, ref = _pose(t), _reference(t)
    rates = real_frame_error_rates(
        real_frame_errors(pose, ref), pose.speed, pose.yaw_rate, ref.speed, ref.yaw_rate
    )
    numeric = _central_difference(real_frame_errors, t)
    assert (rates.xe_dot, rates.ye_dot, rates.theta_e_dot) == pytest.approx(numeric, abs=FD_TOL)


def test_printed_eq5_is_wrong() -> None:
    """Eq. 5 as printed (v_d cos(theta_e) in ye') disagrees with the trajectory; the fix agrees."""
    t = 2.5
    pose, ref = _pose(t), _reference(t)
    error = real_frame_errors(pose, ref)
    printed_ye_dot = -pose.yaw_rate * error.xe + ref.speed * math.cos(error.theta_e)
    numeric_ye_dot = _central_difference(real_frame_errors, t)[1]
    assert abs(printed_ye_dot - numeric_ye_dot) > 0.1  # off by O(v_d) = O(1) m/s


def test_lateral_error_sign_left_of_path_is_positive() -> None:
    ref = ReferenceSample(2.0, 3.0, math.pi / 2, 1.0, 0.0)  # heading +y
    left = VehiclePose(1.0, 3.0, math.pi / 2, 1.0)  # 1 m to the left (towards -x)
    ahead = VehiclePose(2.0, 3.5, math.pi / 2, 1.0)
    # cos(pi/2) = 6e-17: exact up to rounding.
    assert _values(reference_frame_errors(left, ref)) == pytest.approx((0.0, 1.0, 0.0), abs=1e-12)
    assert _values(reference_frame_errors(ahead, ref)) == pytest.approx((0.5, 0.0, 0.0), abs=1e-12)


def test_frames_differ_by_rotation_theta_e() -> None:
    pose = VehiclePose(0.4, 1.1, 0.9, 2.0)
    ref = ReferenceSample(0.0, 0.0, 0.2, 2.0, 0.0)
    in_reference = reference_frame_errors(pose, ref)
    in_real = real_frame_errors(pose, ref)
    # Pure rotations of the same vector: agreement to a few ulps.
    converted = reference_to_real_frame(in_reference)
    assert _values(converted) == pytest.approx(_values(in_real), abs=1e-12)
    back = real_to_reference_frame(in_real)
    assert _values(back) == pytest.approx(_values(in_reference), abs=1e-12)
    assert math.hypot(in_real.xe, in_real.ye) == pytest.approx(math.hypot(0.4, 1.1), abs=1e-12)


@given(st.floats(-1e4, 1e4, allow_nan=False))
def test_wrap_angle_range_and_equivalence(angle: float) -> None:
    wrapped = wrap_angle(angle)
    assert -math.pi <= wrapped < math.pi
    turns = (angle - wrapped) / (2 * math.pi)
    # |angle| <= 1e4 rad: the modulo loses at most ~1e4 * eps ~ 2e-12 rad.
    assert turns == pytest.approx(round(turns), abs=1e-9)


def test_wrap_angle_boundaries() -> None:
    assert wrap_angle(math.pi) == -math.pi
    assert wrap_angle(-math.pi) == -math.pi
    assert wrap_angle(3 * math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(math.nextafter(-math.pi, -4.0)) < math.pi


def test_heading_error_wraps_across_pi() -> None:
    ref = ReferenceSample(0.0, 0.0, math.pi - 0.05, 1.0, 0.0)
    pose = VehiclePose(0.0, 0.0, -math.pi + 0.05, 1.0)  # 0.1 rad counter-clockwise of ref
    for shift in (0.0, 2 * math.pi, -6 * math.pi):
        shifted = VehiclePose(0.0, 0.0, pose.yaw + shift, 1.0)
        assert reference_frame_errors(shifted, ref).theta_e == pytest.approx(0.1, abs=1e-12)
        assert real_frame_errors(shifted, ref).theta_e == pytest.approx(0.1, abs=1e-12)
