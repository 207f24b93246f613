"""Yaw rate <-> front steering angle of the kinematic bicycle (paper eq. 1 and eq. 25).

theta_dot = (v / l) tan(phi)   =>   phi = atan(l * omega / v)

The inverse is singular at v = 0. Low-speed guard: when |v| < guard_speed the division uses
guard_speed instead (a forward-moving car is assumed, also for slightly negative noisy speed
measurements), so phi stays bounded and continuous in v; below the guard the plant then turns
at (|v| / guard_speed) of the requested yaw rate, which it could not exceed at that speed
anyway. The result is finally clipped to +-steering_max.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Default speed below which phi = atan(l w / v) divides by this value instead [m/s].
DEFAULT_GUARD_SPEED = 0.5
#: Default steering limit of the CVC car (NOTES.md): 25 degrees [rad].
DEFAULT_STEERING_MAX = math.radians(25.0)


@dataclass(frozen=True, slots=True)
class SteeringResult:
    """steering_angle [rad] plus which safeguard acted."""

    steering_angle: float
    speed_guard_active: bool
    saturated: bool


def steering_from_yaw_rate(
    yaw_rate: float,
    speed: float,
    wheelbase: float,
    steering_max: float = DEFAULT_STEERING_MAX,
    guard_speed: float = DEFAULT_GUARD_SPEED,
) -> SteeringResult:
    """phi = atan(l omega / v) (eq. 25, also used for the Lyapunov law) with the low-speed guard.

    yaw_rate [rad/s], speed [m/s] (the speed the plant will turn with), wheelbase l [m],
    steering_max [rad] > 0, guard_speed [m/s] > 0.
    """
    guard_active = abs(speed) < guard_speed
    effective_speed = guard_speed if guard_active else speed
    steering_angle = math.atan(wheelbase * yaw_rate / effective_speed)
    saturated = abs(steering_angle) > steering_max
    if saturated:
        steering_angle = math.copysign(steering_max, steering_angle)
    return SteeringResult(steering_angle, guard_active, saturated)


def yaw_rate_from_steering(steering_angle: float, speed: float, wheelbase: float) -> float:
    """theta_dot = (v / l) tan(phi): the kinematic bicycle's yaw rate (paper eq. 1) [rad/s]."""
    return speed * math.tan(steering_angle) / wheelbase
