"""The local path a sampled controller sees: the reference's osculating circle.

A controller on this bench receives one reference sample per step (what the CAN bus carries:
pose x_d, y_d, theta_d, speed v_d, yaw rate omega_d and their rates), not the whole path. The
geometric laws (pure pursuit, Stanley) and the MPC's preview therefore use the circle through
the reference pose with curvature kappa = omega_d / v_d (a straight line when kappa = 0), and
extrapolate v_d and omega_d with v_dot_d and omega_dot_d where stated.

With (xe, ye) a point in the reference frame (eq. 3), its arc-length coordinate s and signed
left offset d from that circle are

    s = atan2(kappa xe, 1 - kappa ye) / kappa,     d = (1 - hypot(kappa xe, 1 - kappa ye)) / kappa

(limits s = xe, d = ye as kappa -> 0), the path heading there is theta_d + kappa s, and the
point at arc length sigma ahead of the reference pose is (sin(kappa sigma) / kappa,
(1 - cos(kappa sigma)) / kappa) in the reference frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from core.types import ReferenceSample

#: Below this |curvature| [1/m] the circle is treated as a straight line.
STRAIGHT_CURVATURE = 1e-6
#: Below this reference speed [m/s] the curvature is taken as 0 (omega_d / v_d undefined).
CURVATURE_SPEED_MIN = 0.1


def reference_curvature(reference: ReferenceSample) -> float:
    """kappa = omega_d / v_d [1/m]; 0 when the reference (nearly) stands still."""
    if abs(reference.speed) < CURVATURE_SPEED_MIN:
        return 0.0
    return reference.yaw_rate / reference.speed


@dataclass(frozen=True, slots=True)
class PathProjection:
    """A point seen from the osculating circle: arc length s [m] from the reference pose to
    its projection, signed left offset d [m], path heading [rad] and curvature [1/m] there."""

    s: float
    offset: float
    heading: float
    curvature: float


def to_reference_frame(reference: ReferenceSample, x: float, y: float) -> tuple[float, float]:
    """R(theta_d) (p - p_d): a world point in the reference frame (eq. 3)."""
    dx, dy = x - reference.x, y - reference.y
    c, s = math.cos(reference.yaw), math.sin(reference.yaw)
    return c * dx + s * dy, -s * dx + c * dy


def project(reference: ReferenceSample, x: float, y: float) -> PathProjection:
    """Project the world point (x, y) on the reference's osculating circle (module docstring)."""
    xe, ye = to_reference_frame(reference, x, y)
    kappa = reference_curvature(reference)
    if abs(kappa) < STRAIGHT_CURVATURE:
        return PathProjection(xe, ye, reference.yaw, 0.0)
    s = math.atan2(kappa * xe, 1.0 - kappa * ye) / kappa
    offset = (1.0 - math.hypot(kappa * xe, 1.0 - kappa * ye)) / kappa
    return PathProjection(s, offset, reference.yaw + kappa * s, kappa)


def point_ahead(reference: ReferenceSample, sigma: float) -> tuple[float, float]:
    """World point at arc length sigma [m] along the osculating circle from the reference pose."""
    kappa = reference_curvature(reference)
    if abs(kappa) < STRAIGHT_CURVATURE:
        lx, ly = sigma, 0.0
    else:
        lx = math.sin(kappa * sigma) / kappa
        ly = (1.0 - math.cos(kappa * sigma)) / kappa
    c, s = math.cos(reference.yaw), math.sin(reference.yaw)
    return reference.x + c * lx - s * ly, reference.y + s * lx + c * ly


def advance_reference(reference: ReferenceSample, horizon: float) -> ReferenceSample:
    """The virtual car `horizon` seconds later, extrapolated with its v_dot and omega_dot
    (constant over the horizon; speed kept >= 0): 8 steps, each an exact arc at the step's
    midpoint speed and yaw rate (exact for constant v_d, omega_d)."""
    if horizon <= 0.0:
        return reference
    steps = 8
    h = horizon / steps
    x, y, yaw = reference.x, reference.y, reference.yaw
    v, w = reference.speed, reference.yaw_rate
    for _ in range(steps):
        v_mid = max(0.0, v + 0.5 * h * reference.accel)
        w_mid = w + 0.5 * h * reference.yaw_accel
        turn = w_mid * h
        chord = h * v_mid * (math.sin(0.5 * turn) / (0.5 * turn) if abs(turn) > 1e-9 else 1.0)
        x += chord * math.cos(yaw + 0.5 * turn)
        y += chord * math.sin(yaw + 0.5 * turn)
        yaw += turn
        v = max(0.0, v + h * reference.accel)
        w += h * reference.yaw_accel
    return ReferenceSample(x, y, yaw, v, w, reference.accel, reference.yaw_accel,
                           reference.t + horizon)  # fmt: skip
