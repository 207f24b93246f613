"""Signal types shared by the controllers, the planner and the bench (SI units throughout).

Axes are the standard ones (ISO 8855 / ENU): x' = v cos(yaw), y' = v sin(yaw), yaw
counter-clockwise from +x. The paper's eq. 1 swaps x and y; see docs/equations.md.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class VehiclePose:
    """Measured state of the real car r (rear-axle reference point).

    x, y [m], yaw [rad], speed [m/s], yaw_rate [rad/s], steering_angle [rad] (actual).
    """

    x: float
    y: float
    yaw: float
    speed: float
    yaw_rate: float = 0.0
    steering_angle: float = 0.0


@dataclass(frozen=True, slots=True)
class ReferenceSample:
    """One sub-waypoint of the virtual car d (paper eq. 2, Section IV).

    x, y [m], yaw [rad], speed v [m/s], yaw_rate omega [rad/s],
    accel v_dot [m/s^2], yaw_accel omega_dot [rad/s^2], t [s].
    """

    x: float
    y: float
    yaw: float
    speed: float
    yaw_rate: float
    accel: float = 0.0
    yaw_accel: float = 0.0
    t: float = 0.0


@dataclass(frozen=True, slots=True)
class Command:
    """Actuator set-points sent to the plant: steering_angle [rad], speed [m/s]."""

    steering_angle: float
    speed: float
