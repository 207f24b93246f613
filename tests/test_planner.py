"""The reference planner (paper Section IV): path geometry, speed profile, sub-waypoints."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from core.path import build_corner_path, corner_blend
from core.planner import SpeedLimits, plan_path, plan_reference, plan_speed_profile
from core.reference import ReferenceTrajectory

TS = 0.1
#: Float round-off allowance for quantities that hold exactly by construction.
EXACT = 1e-9

PROPERTY_SETTINGS = settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)


@st.composite
def open_routes(draw: st.DrawFn) -> dict:
    """Random open polylines whose corners always fit: segments >= 45 m, turns <= 100 deg,
    R <= 12 m, L_s <= 8 m, so each blend's tangent length R tan(50 deg) + L_s < 22.5 m."""
    count = draw(st.integers(2, 6))
    heading = draw(st.floats(-math.pi, math.pi))
    points = [(draw(st.floats(-100, 100)), draw(st.floats(-100, 100)))]
    for i in range(count):
        if i:
            heading += math.radians(draw(st.floats(-100, 100)))
        length = draw(st.floats(45, 90))
        x, y = points[-1]
        points.append((x + length * math.cos(heading), y + length * math.sin(heading)))
    return {
        "waypoints": points,
        "closed": False,
        "corner_radius": draw(st.floats(5, 12)),
        "transition_length": draw(st.floats(1, 8)),
    }


@st.composite
def closed_routes(draw: st.DrawFn) -> dict:
    """Random convex circuits: 3-8 points on a circle (radius 40-100 m), jittered angles."""
    count = draw(st.integers(3, 8))
    radius = draw(st.floats(40, 100))
    angles = [
        2 * math.pi * i / count + draw(st.floats(-0.25, 0.25)) * 2 * math.pi / count
        for i in range(count)
    ]
    return {
        "waypoints": [(radius * math.cos(a), radius * math.sin(a)) for a in angles],
        "closed": True,
        "corner_radius": draw(st.floats(3, 10)),
        "transition_length": draw(st.floats(1, 5)),
        "laps": draw(st.integers(1, 2)),
    }


limits_strategy = st.builds(
    SpeedLimits,
    max_speed=st.floats(1, 15),
    max_accel=st.floats(0.5, 3),
    max_decel=st.floats(0.5, 4),
    max_lateral_accel=st.floats(0.5, 4),
)


def plan_or_skip(route: dict, limits: SpeedLimits) -> ReferenceTrajectory:
    try:
        return plan_reference(limits=limits, ts=TS, **route)
    except ValueError as error:  # a jittered circuit with a side too short for its blends
        assume("corner blends need" not in str(error))
        raise


def check_invariants(route: dict, limits: SpeedLimits, reference: ReferenceTrajectory) -> None:
    """Limits and eq. 2 consistency, with tolerances derived from the path's parameters."""
    v, omega, accel = reference.speed, reference.yaw_rate, reference.accel
    # speed limit and sign: exact by construction (caps and sqrt of v^2 >= 0)
    assert np.all(v <= limits.max_speed * (1 + EXACT))
    assert np.all(v >= 0.0)
    # acceleration limits, at the samples and between them: v(t) is piecewise linear with
    # slopes in [-d, a], so every mean slope over a step lies there too (exact).
    assert np.all(accel <= limits.max_accel * (1 + EXACT))
    assert np.all(accel >= -limits.max_decel * (1 + EXACT))
    mean_accel = np.diff(v) / TS
    assert np.all(mean_accel <= limits.max_accel * (1 + EXACT) + EXACT)
    assert np.all(mean_accel >= -limits.max_decel * (1 + EXACT) - EXACT)
    # lateral acceleration v^2 |kappa| = |v omega| <= a_lat (exact on every interval)
    assert np.all(np.abs(v * omega) <= limits.max_lateral_accel * (1 + EXACT))

    # eq. 2 by the trapezoid rule over each step. Peano bound: |error| <= Ts^2/8 * (jumps of
    # f') + Ts^3/12 * max|f''|. For f = v cos(theta): f' jumps with the acceleration (at most
    # a + d per step), |f''| <= 2 |v_dot| omega + v omega_dot + v omega^2. For f = omega:
    # f' = v_dot kappa + v^2 kappa' jumps by <= (a + d) kappa_max + 2 v^2 kappa'_max, and
    # |f''| <= 3 |v_dot| v kappa'_max. kappa_max = 1/R, kappa'_max = 1/(R L_s),
    # omega <= sqrt(a_lat kappa_max), |v_dot| <= max(a, d).
    a, d, v_max = limits.max_accel, limits.max_decel, limits.max_speed
    a_abs = max(a, d)
    kappa_max = 1.0 / route["corner_radius"]
    kappa_rate_max = kappa_max / route["transition_length"]
    omega_max = math.sqrt(limits.max_lateral_accel * kappa_max)
    omega_dot_max = a_abs * kappa_max + v_max**2 * kappa_rate_max
    tol_xy = TS**2 / 8 * (a + d) + TS**3 / 12 * (
        2 * a_abs * omega_max + v_max * omega_dot_max + v_max * omega_max**2
    )
    tol_yaw = TS**2 / 8 * ((a + d) * kappa_max + 2 * v_max**2 * kappa_rate_max) + TS**3 / 12 * (
        3 * a_abs * v_max * kappa_rate_max
    )
    cos_v, sin_v = v * np.cos(reference.yaw), v * np.sin(reference.yaw)
    residual_x = np.diff(reference.x) - TS * (cos_v[1:] + cos_v[:-1]) / 2
    residual_y = np.diff(reference.y) - TS * (sin_v[1:] + sin_v[:-1]) / 2
    residual_yaw = np.diff(reference.yaw) - TS * (omega[1:] + omega[:-1]) / 2
    assert np.max(np.abs(residual_x)) <= tol_xy
    assert np.max(np.abs(residual_y)) <= tol_xy
    assert np.max(np.abs(residual_yaw)) <= tol_yaw

    # theta continuous (unwrapped): |d theta| <= Ts * omega_max per step
    assert np.max(np.abs(np.diff(reference.yaw))) <= TS * omega_max * (1 + EXACT)
    # curvature continuous: omega changes by at most Ts * omega_dot_max per step (a jump in
    # kappa would move omega by v * delta_kappa within one step; see the arc-only test)
    assert np.max(np.abs(np.diff(omega))) <= TS * omega_dot_max * (1 + EXACT)


@PROPERTY_SETTINGS
@given(route=open_routes(), limits=limits_strategy)
def test_open_routes_respect_limits_and_eq2(route: dict, limits: SpeedLimits) -> None:
    reference = plan_or_skip(route, limits)
    check_invariants(route, limits, reference)
    # starts and ends at rest at the first and last waypoint (the last sample is at most one
    # step before the end: distance <= d Ts^2 / 2 while braking to 0)
    assert reference.speed[0] == 0.0
    assert math.hypot(reference.x[0] - route["waypoints"][0][0],
                      reference.y[0] - route["waypoints"][0][1]) < EXACT * 1e3
    end = route["waypoints"][-1]
    gap = math.hypot(reference.x[-1] - end[0], reference.y[-1] - end[1])
    assert gap <= limits.max_decel * TS**2 / 2 + 1e-6


@PROPERTY_SETTINGS
@given(route=closed_routes(), limits=limits_strategy)
def test_closed_routes_respect_limits_and_close(route: dict, limits: SpeedLimits) -> None:
    reference = plan_or_skip(route, limits)
    check_invariants(route, limits, reference)
    path = plan_path(route["waypoints"], True, route["corner_radius"], route["transition_length"])
    start, end = path.evaluate(0.0), path.evaluate(path.length)
    # the lap closes in position (1 um: round-off of chaining ~20 pieces) and in heading
    assert abs(end.x[0] - start.x[0]) < 1e-6 and abs(end.y[0] - start.y[0]) < 1e-6
    assert abs(end.yaw[0] - start.yaw[0] - 2 * math.pi) < 1e-9  # counter-clockwise polygon
    assert path.lap_turn == pytest.approx(2 * math.pi, abs=0.0)
    # ends at rest at the start, after `laps` laps: yaw wound laps * 2 pi
    gap = math.hypot(reference.x[-1] - reference.x[0], reference.y[-1] - reference.y[0])
    assert gap <= limits.max_decel * TS**2 / 2 + 1e-6
    assert reference.yaw[-1] - reference.yaw[0] == pytest.approx(2 * math.pi * route["laps"],
                                                                 abs=1e-3)


def test_straight_line_duration_matches_trapezoidal_profile() -> None:
    """100 m rest to rest at 3 m/s, a = 1, d = 1.5: T = L/v + v/(2a) + v/(2d) = 35.83 s.

    The profile switches from accelerating to cruising inside one 0.1 m grid interval, which
    costs at most ds / v_max = 0.033 s per switch (two switches)."""
    limits = SpeedLimits(max_speed=3.0, max_accel=1.0, max_decel=1.5)
    path = plan_path([(0.0, 0.0), (100.0, 0.0)])
    profile = plan_speed_profile(path, limits)
    expected = 100.0 / 3.0 + 3.0 / 2.0 + 3.0 / 3.0
    assert profile.duration == pytest.approx(expected, abs=2 * 0.1 / 3.0)
    reference = plan_reference([(0.0, 0.0), (100.0, 0.0)], limits)
    assert reference.speed.max() == pytest.approx(3.0, abs=EXACT)
    assert np.all(reference.yaw == 0.0) and np.all(reference.yaw_rate == 0.0)
    assert len(reference) == math.floor(profile.duration / TS) + 1


def test_sampling_does_not_change_the_motion() -> None:
    """The continuous motion is independent of Ts: Ts = 0.1 s samples = every 2nd of 0.05 s."""
    waypoints = [(0.0, 0.0), (50.0, 0.0), (80.0, 30.0), (80.0, 80.0)]
    coarse = plan_reference(waypoints, ts=0.1)
    fine = plan_reference(waypoints, ts=0.05)
    for name in ("x", "y", "yaw", "speed", "yaw_rate"):
        np.testing.assert_allclose(getattr(fine, name)[::2][: len(coarse)], getattr(coarse, name),
                                   atol=1e-9)


def test_right_angle_arc_corner_has_tangent_length_radius() -> None:
    """With L_s = 0 a 90 deg corner is a plain arc: T = R tan(45 deg) = R."""
    _, tangent = corner_blend(math.pi / 2, 10.0, 0.0)
    assert tangent == pytest.approx(10.0, abs=1e-12)


def test_clothoid_blend_ends_on_the_outgoing_segment() -> None:
    """The blend is placed so its end lies on the next segment, heading along it."""
    waypoints = [(0.0, 0.0), (50.0, 0.0), (50.0 + 40 * math.cos(1.0), 40 * math.sin(1.0))]
    path = build_corner_path(waypoints, 12.0, 6.0)
    last = path.pieces[-1]
    assert last.curvature == 0.0 and last.curvature_rate == 0.0  # the final straight
    # distance of the straight's start from the line through waypoints 1 and 2
    direction = np.array([math.cos(1.0), math.sin(1.0)])
    offset = np.array([last.x, last.y]) - np.array(waypoints[1])
    assert abs(offset[0] * direction[1] - offset[1] * direction[0]) < 1e-9
    assert last.yaw == pytest.approx(1.0, abs=1e-12)
    end = path.evaluate(path.length)
    assert end.x[0] == pytest.approx(waypoints[2][0], abs=1e-9)
    assert end.y[0] == pytest.approx(waypoints[2][1], abs=1e-9)


def test_clothoid_positions_match_fine_numerical_integration() -> None:
    """Gauss-Legendre clothoid positions vs cumulative trapezoid of (cos, sin)(theta) at
    1 mm: the trapezoid's own error is ~ (1e-3)^2/12 * kappa * L ~ 1e-8 m."""
    path = build_corner_path([(0.0, 0.0), (40.0, 0.0), (40.0, 40.0)], 10.0, 8.0)
    s = np.linspace(0.0, path.length, 60001)
    state = path.evaluate(s)
    step = s[1] - s[0]
    x = np.concatenate([[0.0], np.cumsum(step * (np.cos(state.yaw[1:]) + np.cos(state.yaw[:-1]))
                                         / 2)])
    y = np.concatenate([[0.0], np.cumsum(step * (np.sin(state.yaw[1:]) + np.sin(state.yaw[:-1]))
                                         / 2)])
    assert np.max(np.abs(x - state.x)) < 1e-6
    assert np.max(np.abs(y - state.y)) < 1e-6
    assert np.max(np.abs(state.curvature)) == pytest.approx(0.1, abs=1e-12)


def test_curvature_is_continuous_with_transitions_and_jumps_without() -> None:
    """With L_s > 0 kappa(s) has no jump; with L_s = 0 (plain arcs) it jumps by 1/R."""
    waypoints = [(0.0, 0.0), (40.0, 0.0), (40.0, 40.0)]
    for transition, expected_jump in ((6.0, 0.0), (0.0, 0.1)):
        path = build_corner_path(waypoints, 10.0, transition)
        joints = path.breakpoints()[1:-1]
        before = path.evaluate(joints - 1e-9).curvature
        after = path.evaluate(joints + 1e-9).curvature
        assert np.max(np.abs(after - before)) == pytest.approx(expected_jump, abs=1e-6)


def test_gentle_corner_uses_a_larger_radius() -> None:
    """|Delta| < L_s / R: two clothoids only, peak curvature Delta / L_s < 1 / R."""
    spec, _ = corner_blend(math.radians(10.0), 20.0, 10.0)
    assert len(spec) == 2
    peak = spec[0][2] * spec[0][0]
    assert peak == pytest.approx(math.radians(10.0) / 10.0, rel=1e-12)
    assert peak < 1 / 20.0


def test_lateral_limit_slows_the_corners() -> None:
    """On a 90 deg corner of R = 10 m with a_lat = 1 the arc is driven at sqrt(10) m/s."""
    limits = SpeedLimits(max_speed=8.0, max_accel=2.0, max_decel=2.0, max_lateral_accel=1.0)
    reference = plan_reference([(0, 0), (100, 0), (100, 100)], limits, transition_length=4.0)
    on_arc = np.abs(reference.yaw_rate / np.maximum(reference.speed, 1e-9) - 0.1) < 1e-9
    assert on_arc.sum() > 5
    np.testing.assert_allclose(reference.speed[on_arc], math.sqrt(10.0), rtol=1e-9)
    assert reference.speed.max() == pytest.approx(8.0, abs=EXACT)


def test_segment_speed_limit() -> None:
    limits = SpeedLimits(max_speed=5.0)
    waypoints = [(0, 0), (100, 0), (200, 0), (300, 0)]
    reference = plan_reference(waypoints, limits, segment_max_speed=[5.0, 2.0, 5.0])
    middle = (reference.x > 100.0) & (reference.x < 200.0)
    assert reference.speed[middle].max() <= 2.0 + EXACT
    assert reference.speed.max() == pytest.approx(5.0, abs=EXACT)


def test_start_at_speed_and_laps() -> None:
    """A circuit started and ended at cruise speed, two laps: yaw winds 4 pi continuously."""
    limits = SpeedLimits(max_speed=3.0)
    square = [(0, 0), (60, 0), (60, 60), (0, 60)]
    reference = plan_reference(square, limits, closed=True, start_speed=3.0, end_speed=3.0,
                               laps=2)
    assert reference.speed[0] == 3.0
    assert reference.yaw[-1] - reference.yaw[0] == pytest.approx(4 * math.pi, abs=0.05)
    assert np.max(np.abs(np.diff(reference.yaw))) < 0.1


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"waypoints": [(0, 0)]}, "at least 2"),
        ({"waypoints": [(0, 0), (0, 0), (5, 5)]}, "coincide"),
        ({"waypoints": [(0, 0), (10, 0), (10, 10)], "corner_radius": 50.0}, "corner blends need"),
        ({"waypoints": [(0, 0), (50, 0), (0, 1)]}, "sharper than"),
        ({"waypoints": [(0, 0), (50, 0)], "laps": 2}, "closed"),
        ({"waypoints": [(0, 0), (50, 0)], "start_speed": 4.0}, "exceeds max_speed"),
        ({"waypoints": [(0, 0), (2, 0)], "start_speed": 3.0}, "cannot keep start_speed"),
        ({"waypoints": [(0, 0), (2, 0)], "end_speed": 3.0}, "cannot reach end_speed"),
        ({"waypoints": [(0, 0), (50, 0)], "ts": 0.0}, "ts must be"),
        ({"waypoints": [(0, 0), (math.nan, 0)]}, "finite"),
        ({"waypoints": [(0, 0), (50, 0), (100, 0)], "segment_max_speed": [1.0]}, "per segment"),
        ({"waypoints": [(0, 0), (50, 0), (50, 50)], "corner_radius": -1.0}, "corner_radius"),
    ],
)
def test_bad_input_raises_value_error(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        plan_reference(**kwargs)


@pytest.mark.parametrize("field", ["max_speed", "max_accel", "max_decel", "max_lateral_accel"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.inf, math.nan])
def test_speed_limits_validate(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        SpeedLimits(**{field: value})


def test_repeated_closing_waypoint_is_the_same_circuit() -> None:
    square = [(0.0, 0.0), (60.0, 0.0), (60.0, 60.0), (0.0, 60.0)]
    plain = plan_reference(square, closed=True, corner_radius=[10.0, 12.0, 14.0, 16.0])
    repeated = plan_reference([*square, square[0]], closed=True,
                              corner_radius=[10.0, 12.0, 14.0, 16.0, 10.0])
    assert repeated == plain
