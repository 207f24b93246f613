"""Tracking-error models between the real car r and the virtual reference car d (eqs. 3-5).

Standard axes (x' = v cos(theta), y' = v sin(theta)); R(a) = [[cos a, sin a], [-sin a, cos a]].

Reference frame (eq. 3, corrected sign of theta_e; dynamics = eq. 4):
    [xe, ye] = R(theta_d) (p_r - p_d),    theta_e = theta_r - theta_d
    xe' =  omega_d ye + v_r cos(theta_e) - v_d
    ye' = -omega_d xe + v_r sin(theta_e)
    theta_e' = omega_r - omega_d
  xe is the longitudinal, ye the lateral error (ye > 0: car left of the path).

Real-car frame (dynamics = eq. 5 with its misprint v_d cos -> v_d sin corrected):
    [xe, ye] = R(theta_r) (p_r - p_d),    theta_e = theta_r - theta_d
    xe' =  omega_r ye + v_r - v_d cos(theta_e)
    ye' = -omega_r xe + v_d sin(theta_e)
    theta_e' = omega_r - omega_d

The two frames differ by one rotation: [xe, ye]_real = R(theta_e) [xe, ye]_reference.
theta_e is always wrapped to [-pi, pi).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from core.types import ReferenceSample, VehiclePose

TWO_PI = 2.0 * math.pi


def wrap_angle(angle: float) -> float:
    """Wrap an angle [rad] to [-pi, pi)."""
    wrapped = (angle + math.pi) % TWO_PI - math.pi
    # Float rounding can land exactly on +pi for inputs just below -pi; keep the half-open range.
    return -math.pi if wrapped >= math.pi else wrapped


@dataclass(frozen=True, slots=True)
class TrackingError:
    """Position error [m] along (xe) and across (ye) the frame's x axis, heading error [rad]."""

    xe: float
    ye: float
    theta_e: float


@dataclass(frozen=True, slots=True)
class ErrorRates:
    """Time derivatives of a TrackingError: xe_dot, ye_dot [m/s], theta_e_dot [rad/s]."""

    xe_dot: float
    ye_dot: float
    theta_e_dot: float


def _rotated_position_error(
    pose: VehiclePose, ref: ReferenceSample, angle: float
) -> tuple[float, float]:
    """R(angle) (p_r - p_d)."""
    dx = pose.x - ref.x
    dy = pose.y - ref.y
    cos_a = math.cos(angle)
    sin_a = math.sin(angle)
    return cos_a * dx + sin_a * dy, -sin_a * dx + cos_a * dy


def reference_frame_errors(pose: VehiclePose, ref: ReferenceSample) -> TrackingError:
    """Eq. 3 (with theta_e = theta_r - theta_d): errors in the virtual car's frame."""
    xe, ye = _rotated_position_error(pose, ref, ref.yaw)
    return TrackingError(xe, ye, wrap_angle(pose.yaw - ref.yaw))


def real_frame_errors(pose: VehiclePose, ref: ReferenceSample) -> TrackingError:
    """Errors in the real car's frame (eq. 5): [xe, ye] = R(theta_r)(p_r - p_d)."""
    xe, ye = _rotated_position_error(pose, ref, pose.yaw)
    return TrackingError(xe, ye, wrap_angle(pose.yaw - ref.yaw))


def reference_to_real_frame(error: TrackingError) -> TrackingError:
    """[xe, ye]_real = R(theta_e) [xe, ye]_reference (theta_e is frame independent)."""
    cos_e = math.cos(error.theta_e)
    sin_e = math.sin(error.theta_e)
    return TrackingError(
        cos_e * error.xe + sin_e * error.ye, -sin_e * error.xe + cos_e * error.ye, error.theta_e
    )


def real_to_reference_frame(error: TrackingError) -> TrackingError:
    """[xe, ye]_reference = R(-theta_e) [xe, ye]_real."""
    cos_e = math.cos(error.theta_e)
    sin_e = math.sin(error.theta_e)
    return TrackingError(
        cos_e * error.xe - sin_e * error.ye, sin_e * error.xe + cos_e * error.ye, error.theta_e
    )


def reference_frame_error_rates(
    error: TrackingError, v_r: float, omega_r: float, v_d: float, omega_d: float
) -> ErrorRates:
    """Eq. 4: error dynamics in the reference frame (speeds [m/s], yaw rates [rad/s])."""
    return ErrorRates(
        omega_d * error.ye + v_r * math.cos(error.theta_e) - v_d,
        -omega_d * error.xe + v_r * math.sin(error.theta_e),
        omega_r - omega_d,
    )


def real_frame_error_rates(
    error: TrackingError, v_r: float, omega_r: float, v_d: float, omega_d: float
) -> ErrorRates:
    """Eq. 5, corrected (ye' has v_d sin(theta_e)): error dynamics in the real car's frame."""
    return ErrorRates(
        omega_r * error.ye + v_r - v_d * math.cos(error.theta_e),
        -omega_r * error.xe + v_d * math.sin(error.theta_e),
        omega_r - omega_d,
    )
