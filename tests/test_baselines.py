"""The baseline laws (pure pursuit, Stanley, LQR, MPC), the speed schedules of the paper's laws
and the lag-compensation wrapper: their equations (analytic / symbolic checks) and closed-loop
properties on the tiny ideal plant of tests/closed_loop_helpers.py (lockstep, seeded)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from closed_loop_helpers import circle, offset_pose, run_closed_loop, straight_line
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.geometry import advance_reference, point_ahead, project
from controllers.lag_compensation import predict_pose
from controllers.lqr import discretize, lqr_gain, path_error_model
from controllers.lyapunov import LyapunovGains, LyapunovOptions, scheduled_gains
from controllers.mpc import stage_matrices
from controllers.pure_pursuit import pure_pursuit_curvature
from controllers.registry import make_controller
from controllers.sliding_mode import SlidingModeGains, SlidingModeOptions
from controllers.sliding_mode import scheduled_gains as smc_scheduled_gains
from controllers.stanley import front_axle_image
from core.status import ControllerStatus
from core.types import Command, ReferenceSample, VehiclePose

L = 1.794
BASELINES = ("pure_pursuit", "stanley", "lqr", "mpc")


# --- the local path: the reference's osculating circle ----------------------------------------


@settings(max_examples=200)
@given(st.floats(-0.2, 0.2).filter(lambda k: abs(k) > 1e-4), st.floats(-3.0, 3.0),
       st.floats(-30.0, 30.0), st.floats(-2.0, 2.0))  # fmt: skip
def test_points_of_the_circle_project_onto_themselves(kappa, yaw, sigma, offset) -> None:
    """A point `offset` left of the circle at arc `sigma` projects back to (sigma, offset)."""
    if abs(kappa * sigma) > 3.0 or kappa * offset > 0.9:  # beyond half a turn / the centre
        return
    ref = ReferenceSample(3.0, -2.0, yaw, 5.0, 5.0 * kappa)
    x, y = point_ahead(ref, sigma)
    heading = yaw + kappa * sigma
    x, y = x - offset * math.sin(heading), y + offset * math.cos(heading)
    here = project(ref, x, y)
    assert here.s == pytest.approx(sigma, abs=1e-7)
    assert here.offset == pytest.approx(offset, abs=1e-7)
    assert math.remainder(here.heading - heading, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_straight_reference_projection_is_the_reference_frame_error() -> None:
    ref = ReferenceSample(1.0, 1.0, 0.5, 3.0, 0.0)
    here = project(ref, 1.0 + math.cos(0.5) * 2.0 - math.sin(0.5), 1.0 + math.sin(0.5) * 2.0
                   + math.cos(0.5))  # fmt: skip
    assert (here.s, here.offset) == pytest.approx((2.0, 1.0))


def test_advance_reference_follows_the_circle_exactly() -> None:
    ref = circle(20.0, 4.0)
    ahead = advance_reference(ref(1.0), 0.7)
    truth = ref(1.7)
    assert (ahead.x, ahead.y, math.remainder(ahead.yaw - truth.yaw, 2 * math.pi)) == \
        pytest.approx((truth.x, truth.y, 0.0), abs=1e-9)  # fmt: skip


# --- pure pursuit (Coulter 1992) --------------------------------------------------------------


@settings(max_examples=200)
@given(st.floats(0.5, 30.0), st.floats(-20.0, 20.0))
def test_coulter_arc_passes_through_the_goal_point(gx, gy) -> None:
    """gamma = 2 g_y / L^2 is the circle tangent to the heading at the car through the goal."""
    gamma = pure_pursuit_curvature(gx, gy)
    if abs(gamma) < 1e-9:
        assert gy == pytest.approx(0.0, abs=1e-6)
        return
    radius = 1.0 / gamma
    assert gx * gx + (gy - radius) ** 2 == pytest.approx(radius * radius, rel=1e-9)


@pytest.mark.parametrize("law", ["pure_pursuit", "stanley"])
def test_geometric_laws_are_exact_on_a_circle(law: str) -> None:
    """On the path, tangent to it: phi = atan(l / R) (steady-state cornering), no error."""
    ref = circle(30.0, 6.0)(2.0)
    pose = VehiclePose(ref.x, ref.y, ref.yaw, ref.speed, ref.yaw_rate, math.atan(L / 30.0))
    command = make_controller(law, options={"accel_feedforward": 0.0}).step(pose, ref, 0.1)
    assert command.steering_angle == pytest.approx(math.atan(L / 30.0), abs=1e-9)
    assert command.speed == pytest.approx(6.0)


def test_stanley_front_axle_image_is_the_concentric_circle() -> None:
    """The virtual car's front axle runs on radius sqrt(R^2 + l^2), heading theta + atan(l/R)."""
    radius = 25.0
    front = front_axle_image(circle(radius, 5.0)(3.0), L)
    centre = (0.0, radius)
    assert math.hypot(front.x - centre[0], front.y - centre[1]) == pytest.approx(
        math.hypot(radius, L))
    assert front.yaw_rate / front.speed == pytest.approx(1.0 / math.hypot(radius, L))


def test_stanley_steers_back_towards_the_path_and_softens_at_speed() -> None:
    ref = ReferenceSample(0.0, 0.0, 0.0, 5.0, 0.0)
    law = make_controller("stanley")
    left = law.step(VehiclePose(0.0, 0.5, 0.0, 5.0), ref, 0.1).steering_angle
    assert left < 0.0
    fast = make_controller("stanley").step(VehiclePose(0.0, 0.5, 0.0, 20.0), ref, 0.1)
    assert abs(fast.steering_angle) < abs(left)  # atan(k e / (k_soft + v))
    assert left == pytest.approx(-math.atan(2.5 * 0.5 / (1.0 + 5.0)), abs=1e-9)


# --- LQR ----------------------------------------------------------------------------------------


def test_zoh_discretisation_matches_the_closed_form() -> None:
    """ye+ of the chain ye' = v te, te' = (v/l) d, d' = (u - d)/tau, from d = u = 0, te = 1."""
    v, tau, ts = 7.0, 0.1, 0.1
    ad, bd = discretize(*path_error_model(v, L, tau), ts)
    assert ad[0] == pytest.approx([1.0, v * ts, v * v / L * (tau * ts - tau * tau
                                   * (1 - math.exp(-ts / tau)))])  # fmt: skip
    assert bd[2, 0] == pytest.approx(1.0 - math.exp(-ts / tau))


@settings(max_examples=40)
@given(st.floats(0.5, 25.0), st.floats(1.0, 500.0), st.floats(0.1, 50.0), st.floats(0.1, 20.0))
def test_lqr_gain_stabilises_the_model_and_solves_the_riccati_equation(v, q_lat, q_head, r) -> None:
    ad, bd = discretize(*path_error_model(v, L, 0.1), 0.1)
    q, rr = np.diag([q_lat, q_head, 0.1]), np.array([[r]])
    k = lqr_gain(ad, bd, q, rr)
    assert np.max(np.abs(np.linalg.eigvals(ad - bd @ k))) < 1.0
    from scipy.linalg import solve_discrete_are

    p = solve_discrete_are(ad, bd, q, rr)
    residual = ad.T @ p @ ad - p - ad.T @ p @ bd @ k + q
    assert np.max(np.abs(residual)) < 1e-6 * max(1.0, np.max(np.abs(p)))


def test_lqr_schedule_interpolates_between_riccati_nodes() -> None:
    law = make_controller("lqr")
    ad, bd = discretize(*path_error_model(10.0, L, 0.1), 0.1)
    exact = lqr_gain(ad, bd, np.diag([40.0, 4.0, 0.1]), np.array([[2.0]]))[0]
    assert law.gain_at(10.0, 0.1) == pytest.approx(exact)
    middle = law.gain_at(10.25, 0.1)
    assert middle == pytest.approx(0.5 * (law.gain_at(10.0, 0.1) + law.gain_at(10.5, 0.1)))


# --- MPC ----------------------------------------------------------------------------------------


def test_mpc_stage_model_predicts_the_plant_to_second_order() -> None:
    """One ZOH stage of the linearised model vs the lagged kinematic bicycle, small errors."""
    from closed_loop_helpers import advance

    v_d, w_d = 8.0, 8.0 / 40.0
    phi_d = math.atan(L * w_d / v_d)
    ad, bd, cd = stage_matrices(np.array([v_d]), np.array([w_d]), np.array([phi_d]), 0.1, L,
                                0.1, 0.1)  # fmt: skip
    ref0, ref1 = circle(40.0, v_d)(0.0), circle(40.0, v_d)(0.1)
    for scale in (1e-2, 1e-3):
        pose = offset_pose(ref0, 2.0 * scale, 3.0 * scale)
        state = (pose.x, pose.y, pose.yaw, v_d + scale, phi_d + scale)
        u = (phi_d + 2.0 * scale, v_d - scale)
        x0 = np.array([*_errors(state, ref0), state[4], state[3]])
        predicted = ad[0] @ x0 + bd[0] @ np.array(u) + cd[0]
        after = advance(state, *u, 0.1)
        actual = np.array([*_errors(after, ref1), after[4], after[3]])
        assert np.max(np.abs(predicted - actual)) < 20.0 * scale * scale


def _errors(state, ref):
    from core.error_model import reference_frame_errors

    e = reference_frame_errors(VehiclePose(state[0], state[1], state[2], state[3]), ref)
    return e.xe, e.ye, e.theta_e


def test_mpc_respects_its_constraints_in_closed_loop() -> None:
    law = make_controller("mpc", options={"steering_rate_max": 0.5, "accel_max": 1.0})
    ref = straight_line(6.0)
    result = run_closed_loop(law, ref, 8.0, initial_pose=offset_pose(ref(0.0), 1.0, 0.2))
    rate = np.abs(np.diff(result.steering_cmd)) / 0.1
    assert np.max(rate) <= 0.5 + 1e-3
    assert np.max(np.abs(result.steering_cmd)) <= math.radians(25.0) + 1e-9
    assert not np.any(result.status.astype(int) & ControllerStatus.SOLVER_FALLBACK)
    assert abs(result.lateral_error[-1]) < 0.05


def test_mpc_infeasible_constraints_give_the_documented_safe_command() -> None:
    """Measured 30 m/s above speed_max 25 with decel_max 3: no v_c satisfies both."""
    law = make_controller("mpc", options={"decel_max": 3.0})
    ref = ReferenceSample(0.0, 0.0, 0.0, 20.0, 0.0)
    pose = VehiclePose(0.0, 0.1, 0.0, 30.0, 0.0, 0.05)
    command = law.step(pose, ref, 0.1)
    assert int(law.internals["status"]) & ControllerStatus.SOLVER_FALLBACK
    assert command.speed == pytest.approx(25.0)  # clip(30 - 3 * 0.1, 0, 25)
    assert command.steering_angle == pytest.approx(0.0)  # 0.05 moved to phi_d = 0 (rate 0.1)
    assert law.solver_stats()["fallbacks"] == 1
    assert law.step(VehiclePose(0.0, 0.1, 0.0, 20.0), ref, 0.1).speed > 0.0
    assert not int(law.internals["status"]) & ControllerStatus.SOLVER_FALLBACK


# --- speed schedules (sympy: the linearised lateral loops) ------------------------------------


def test_lyapunov_lateral_loop_is_s2_k3_s_k2_v2_and_the_schedule_fixes_wn_zeta() -> None:
    ye, te, v, k2, k3, s = sp.symbols("ye te v k2 k3 s", real=True)
    ye_dot = v * sp.sin(te)  # real frame, straight path, xe = 0
    te_dot = -k2 * v * (1 - te**2 / 6) * ye - k3 * te  # eq. 8, omega_d = 0, sinc to O(te^3)
    jac = sp.Matrix([ye_dot, te_dot]).jacobian([ye, te]).subs({ye: 0, te: 0})
    assert jac == sp.Matrix([[0, v], [-k2 * v, -k3]])
    assert sp.expand((s * sp.eye(2) - jac).det()) == sp.expand(s**2 + k3 * s + k2 * v**2)
    options = LyapunovOptions(schedule="speed", natural_frequency=2.0, damping=0.8)
    for speed in (0.3, 1.0, 5.0, 15.0):
        gains = scheduled_gains(LyapunovGains(), options, speed)
        v_s = max(speed, 1.0)
        assert math.sqrt(gains.k2) * v_s == pytest.approx(2.0)
        assert gains.k3 / (2.0 * math.sqrt(gains.k2) * v_s) == pytest.approx(0.8)


def test_lyapunov_integral_places_the_third_pole() -> None:
    """With z = int ye dt: d3ye + k3 d2ye + k2 v^2 dye + ki v^2 ye = 0, and the rule's gains
    make it (s^2 + 2 zeta wn s + wn^2)(s + p) at every speed."""
    s, v, wn, zeta, p = sp.symbols("s v wn zeta p", positive=True)
    k2 = (wn**2 + 2 * zeta * wn * p) / v**2
    k3 = 2 * zeta * wn + p
    ki = wn**2 * p / v**2
    jac = sp.Matrix([[0, 1, 0], [0, 0, v], [-ki * v, -k2 * v, -k3]])  # (z, ye, theta_e)
    char = (s * sp.eye(3) - jac).det()
    assert sp.simplify(char - (s**2 + 2 * zeta * wn * s + wn**2) * (s + p)) == 0
    from controllers.lyapunov import scheduled_gains_and_integral

    options = LyapunovOptions(schedule="speed", natural_frequency=2.0, damping=0.8,
                              integral_pole=0.5)  # fmt: skip
    gains, k_i = scheduled_gains_and_integral(LyapunovGains(), options, 10.0)
    assert (gains.k2 * 100.0, gains.k3, k_i * 100.0) == pytest.approx((4.0 + 1.6, 3.7, 2.0))


def test_smc_scheduled_lateral_loop_is_speed_independent() -> None:
    """Printed eq. 24, straight path, linearised: s^2 + (P2 + lam) s + P2 lam = (s+P2)(s+lam)
    once k3 = c v and k2 = lam (1 + c)."""
    v, k2, k3, p2, s, ye, te, lam, c = sp.symbols("v k2 k3 P2 s ye te lam c", positive=True)
    ye_dot = v * te
    s2 = ye_dot + k2 * ye + k3 * te
    a2 = -p2 * s2 - k2 * ye_dot  # r2 - b2 without the switching term, omega_d = 0
    omega = a2 / (v + k3)  # eq. 21/24 corrected, theta_e -> 0
    jac = sp.Matrix([ye_dot, omega]).jacobian([ye, te])
    char = sp.simplify((s * sp.eye(2) - jac).det().subs({k3: c * v, k2: lam * (1 + c)}))
    assert sp.simplify(char - (s + p2) * (s + lam)) == 0
    # with the integral z = int ye: on s2 + kI z = 0, s^2 + lam s + kI / (1 + c)
    z, k_i = sp.symbols("z k_i", positive=True)
    theta_on_surface = -(k2 * ye + k_i * z) / (v + k3)
    assert sp.simplify((s2 + k_i * z).subs(te, theta_on_surface)) == 0
    jac_z = sp.Matrix([ye, ye_dot.subs(te, theta_on_surface)]).jacobian([z, ye])
    char_z = sp.simplify((s * sp.eye(2) - jac_z).det().subs({k3: c * v, k2: lam * (1 + c)}))
    assert sp.simplify(char_z - (s**2 + lam * s + k_i / (1 + c))) == 0
    options = SlidingModeOptions(schedule="speed", surface_rate=1.2, heading_ratio=0.5)
    gains = smc_scheduled_gains(SlidingModeGains(), options, 12.0)
    assert (gains.k2, gains.k3) == pytest.approx((1.2 * 1.5, 6.0))


# --- lag compensation ---------------------------------------------------------------------------


def test_predicted_pose_is_the_exact_arc_when_the_actuators_have_settled() -> None:
    phi, v, horizon = 0.1, 5.0, 0.15
    pose = VehiclePose(0.0, 0.0, 0.0, v, v * math.tan(phi) / L, phi)
    out = predict_pose(pose, Command(phi, v), horizon, L, 0.1)
    w = v * math.tan(phi) / L
    assert (out.x, out.y, out.yaw) == pytest.approx(
        (math.sin(w * horizon) / w * v, (1 - math.cos(w * horizon)) / w * v, w * horizon),
        abs=1e-6)  # fmt: skip


def test_lag_compensation_reduces_the_curve_entry_error() -> None:
    ref = circle(30.0, 12.0)
    plain = make_controller("lyapunov", options={"schedule": "speed"})
    predicted = make_controller("lyapunov", options={"schedule": "speed",
                                                     "lag_compensation": "predict"})
    e_plain = run_closed_loop(plain, ref, 6.0).max_lateral_error()
    e_predicted = run_closed_loop(predicted, ref, 6.0).max_lateral_error()
    assert e_predicted < 0.6 * e_plain  # measured: 5.6 vs 10.9 cm


# --- closed loop: every baseline and scheduled law converges -----------------------------------


@pytest.mark.parametrize("law", [*BASELINES, "lyapunov-scheduled", "smc-scheduled"])
@settings(max_examples=4, derandomize=True, deadline=None)
@given(speed=st.floats(2.0, 15.0), lateral=st.floats(-1.0, 1.0), heading=st.floats(-0.3, 0.3))
def test_converges_from_an_offset_on_a_straight(law, speed, lateral, heading) -> None:
    ref = straight_line(speed)
    result = run_closed_loop(make_controller(law), ref, 12.0,
                             initial_pose=offset_pose(ref(0.0), lateral, heading))  # fmt: skip
    assert result.max_lateral_error(start=10.0) < 0.03
    assert np.max(np.abs(result.heading_error[result.window(10.0)])) < math.radians(2.0)


@pytest.mark.parametrize("law", [*BASELINES, "lyapunov-scheduled", "smc-scheduled"])
def test_tracks_an_r30_circle_at_12_m_s_within_5_cm(law: str) -> None:
    assert run_closed_loop(make_controller(law), circle(30.0, 12.0), 8.0).max_lateral_error(
        start=3.0) < 0.05
