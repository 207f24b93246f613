"""Symbolic re-derivation (sympy) of the error dynamics, V' of the Lyapunov law and the SMC
equivalent control, compared with the implemented expressions (lambdified, random points)."""

from __future__ import annotations

import functools
import math
import random

import pytest
import sympy as sp

from controllers.lyapunov import LyapunovGains, lyapunov_law
from controllers.sliding_mode import SlidingModeGains, SlidingModeOptions, sliding_mode_law
from core.error_model import (
    TrackingError,
    real_frame_error_rates,
    reference_frame_error_rates,
)
from core.types import ReferenceSample

t = sp.symbols("t", real=True)
xr, yr, thr, xd, yd, thd, vr, vd = (
    sp.Function(name, real=True)(t)
    for name in ("x_r", "y_r", "theta_r", "x_d", "y_d", "theta_d", "v_r", "v_d")
)
w_r, w_d = sp.symbols("omega_r omega_d", real=True)
XE, YE, TE, VR, VD = sp.symbols("x_e y_e theta_e v_r v_d", real=True)
K1, K2, K3 = sp.symbols("k1 k2 k3", positive=True)

KINEMATICS = {
    xr.diff(t): vr * sp.cos(thr),
    yr.diff(t): vr * sp.sin(thr),
    thr.diff(t): w_r,
    xd.diff(t): vd * sp.cos(thd),
    yd.diff(t): vd * sp.sin(thd),
    thd.diff(t): w_d,
}

#: Random evaluation points: moderate magnitudes so that 1e-10 relative agreement is rounding.
RNG = random.Random(3)
N_POINTS = 50
NUMERIC_TOL = 1e-10


def _frame_errors(angle):
    dx, dy = xr - xd, yr - yd
    return (
        sp.cos(angle) * dx + sp.sin(angle) * dy,
        -sp.sin(angle) * dx + sp.cos(angle) * dy,
        thr - thd,
    )


def _derived_rates(errors):
    return [sp.expand(e.diff(t).subs(KINEMATICS)) for e in errors]


@pytest.mark.parametrize("frame", ["reference", "real"])
def test_error_dynamics(frame: str) -> None:
    errors = _frame_errors(thd if frame == "reference" else thr)
    derived = _derived_rates(errors)
    if frame == "reference":  # eq. 4
        model = [w_d * YE + VR * sp.cos(TE) - VD, -w_d * XE + VR * sp.sin(TE), w_r - w_d]
    else:  # eq. 5 corrected
        model = [w_r * YE + VR - VD * sp.cos(TE), -w_r * XE + VD * sp.sin(TE), w_r - w_d]
    for got, expected in zip(derived, model, strict=True):
        in_kinematic_terms = expected.subs(
            {VR: vr, VD: vd, XE: errors[0], YE: errors[1], TE: errors[2]}
        )
        assert sp.simplify(in_kinematic_terms - got) == 0
    # Compare the model with the implementation at random points.
    implementation = reference_frame_error_rates if frame == "reference" else real_frame_error_rates
    model_f = sp.lambdify((XE, YE, TE, VR, w_r, VD, w_d), model, "math")
    for _ in range(N_POINTS):
        args = [RNG.uniform(-3, 3) for _ in range(7)]
        rates = implementation(TrackingError(*args[:3]), *args[3:])
        assert (rates.xe_dot, rates.ye_dot, rates.theta_e_dot) == pytest.approx(
            model_f(*args), rel=NUMERIC_TOL, abs=NUMERIC_TOL
        )


def test_printed_eq5_does_not_follow_from_the_kinematics() -> None:
    errors = _frame_errors(thr)
    derived_ye = _derived_rates(errors)[1]
    printed = (-w_r * XE + VD * sp.cos(TE)).subs({VD: vd})
    residual = sp.simplify(printed.subs({XE: errors[0], TE: errors[2]}) - derived_ye)
    assert residual != 0


def _lyapunov_vdot(rates_model, k2_in_v: bool):
    sinc = sp.sin(TE) / TE
    v_cmd = VD * sp.cos(TE) - K1 * XE  # eq. 8
    w_cmd = w_d - K2 * VD * sinc * YE - K3 * TE
    rates = [r.subs({VR: v_cmd, w_r: w_cmd}) for r in rates_model]
    weight = K2 if k2_in_v else 1
    return sp.simplify(weight * (XE * rates[0] + YE * rates[1]) + TE * rates[2])


REFERENCE_MODEL = [w_d * YE + VR * sp.cos(TE) - VD, -w_d * XE + VR * sp.sin(TE), w_r - w_d]
REAL_MODEL = [w_r * YE + VR - VD * sp.cos(TE), -w_r * XE + VD * sp.sin(TE), w_r - w_d]
TARGET_VDOT = -K1 * K2 * XE**2 - K3 * TE**2  # eq. 10


def test_lyapunov_vdot_exact_in_real_frame() -> None:
    assert sp.simplify(_lyapunov_vdot(REAL_MODEL, k2_in_v=True) - TARGET_VDOT) == 0


def test_lyapunov_vdot_residuals() -> None:
    """Reference frame: nonzero, sign-indefinite residual; eq. 9 without k2: nonzero residual."""
    residual = sp.simplify(_lyapunov_vdot(REFERENCE_MODEL, k2_in_v=True) - TARGET_VDOT)
    assert residual != 0
    assert sp.simplify(residual.subs(TE, 0)) == 0  # vanishes on theta_e = 0: small near it
    f = sp.lambdify((XE, YE, TE, VD, w_d, K1, K2, K3), residual, "math")
    values = [
        f(RNG.uniform(-2, 2), RNG.uniform(-2, 2), RNG.uniform(-1, 1), 3.0, 0.0, 0.9, 1.1, 3.0)
        for _ in range(200)
    ]
    assert min(values) < 0.0 < max(values)
    no_k2 = sp.simplify(_lyapunov_vdot(REAL_MODEL, k2_in_v=False) - TARGET_VDOT)
    assert no_k2 != 0
    assert sp.simplify(no_k2.subs(K2, 1)) == 0


def test_lyapunov_law_matches_eq8() -> None:
    sinc = sp.sin(TE) / TE
    law = sp.lambdify(
        (XE, YE, TE, VD, w_d, K1, K2, K3),
        [VD * sp.cos(TE) - K1 * XE, w_d - K2 * VD * sinc * YE - K3 * TE],
        "math",
    )
    gains = LyapunovGains()
    for _ in range(N_POINTS):
        xe, ye, te, v_d, omega_d = (RNG.uniform(-2, 2) for _ in range(5))
        te = te if abs(te) > 1e-3 else 0.5  # symbolic sinc has a removable singularity at 0
        got = lyapunov_law(TrackingError(xe, ye, te), v_d, omega_d, gains)
        assert got == pytest.approx(
            law(xe, ye, te, v_d, omega_d, gains.k1, gains.k2, gains.k3),
            rel=NUMERIC_TOL,
            abs=NUMERIC_TOL,
        )


# --- SMC: surfaces along the reference-frame model (eq. 4) ------------------------------------

xe_t, ye_t, te_t, vr_t, vd_t, wd_t = (
    sp.Function(name, real=True)(t) for name in ("xe", "ye", "te", "vr", "vd", "wd")
)
U_VDOT, U_W, VDDOT, WDDOT, W_MEAS = sp.symbols("u_vdot u_omega vd_dot wd_dot omega_meas", real=True)
Q1, P1, Q2, P2, SW1, SW2 = sp.symbols("Q1 P1 Q2 P2 sw1 sw2", real=True)

XE_DOT = wd_t * ye_t + vr_t * sp.cos(te_t) - vd_t
YE_DOT = -wd_t * xe_t + vr_t * sp.sin(te_t)
S1 = XE_DOT + K1 * xe_t
S2 = YE_DOT + K2 * ye_t + K3 * te_t
FLOW = {
    xe_t.diff(t): XE_DOT,
    ye_t.diff(t): YE_DOT,
    te_t.diff(t): U_W - wd_t,
    vr_t.diff(t): U_VDOT,
    vd_t.diff(t): VDDOT,
    wd_t.diff(t): WDDOT,
}
PLAIN = {xe_t: XE, ye_t: YE, te_t: TE, vr_t: VR, vd_t: VD, wd_t: w_d}


def _plain(expression):
    return sp.expand(expression.subs(FLOW).subs(PLAIN))


S1_DOT = _plain(S1.diff(t))
S2_DOT = _plain(S2.diff(t))


def test_surface_derivative_signs_and_denominators() -> None:
    """Eq. 18's v_r sin(theta_e) theta_e' term has a minus sign; the SMC's denominators."""
    coefficient = sp.simplify(S1_DOT.coeff(U_W))
    assert sp.simplify(coefficient - (-VR * sp.sin(TE))) == 0
    assert sp.simplify(S2_DOT.coeff(U_W) - (VR * sp.cos(TE) + K3)) == 0  # not v_r sin + k3
    jacobian = sp.Matrix(
        [[S1_DOT.coeff(U_VDOT), S1_DOT.coeff(U_W)], [S2_DOT.coeff(U_VDOT), S2_DOT.coeff(U_W)]]
    )
    assert sp.simplify(jacobian.det() - (VR + K3 * sp.cos(TE))) == 0


def _reaching(reading: str):
    r1 = -Q1 * S1.subs(PLAIN) - P1 * SW1
    if reading == "reaching_law":
        r2 = -Q2 * S2.subs(PLAIN) - P2 * SW2
    else:
        r2 = -P2 * S2.subs(PLAIN) - Q2 * SW2
    return r1, r2


def _solve_linear(expression, unknown):
    """Root of an expression affine in `unknown` (all SMC equations are)."""
    slope = expression.diff(unknown)
    assert slope.diff(unknown) == 0
    return -expression.subs(unknown, 0) / slope


@functools.cache
def _joint_solution(reading: str):
    r1, r2 = _reaching(reading)
    system = [S1_DOT - r1, S2_DOT - r2]
    (solution,) = sp.linsolve(system, [U_VDOT, U_W])
    return solution


@functools.cache
def _sequential_solution(reading: str):
    r1, r2 = _reaching(reading)
    # Eq. 20/22: solve s1' = r1 for v_r' with theta_e' = omega_meas - omega_d measured.
    v_dot = _solve_linear(S1_DOT.subs(U_W, W_MEAS) - r1, U_VDOT)
    omega = _solve_linear(S2_DOT.subs(U_VDOT, v_dot) - r2, U_W)
    return v_dot, omega


ARGS = (XE, YE, TE, VR, W_MEAS, VD, w_d, VDDOT, WDDOT, K1, K2, K3, Q1, P1, Q2, P2, SW1, SW2)


@pytest.mark.parametrize("derivation", ["joint", "sequential"])
@pytest.mark.parametrize("reading", ["printed", "reaching_law"])
@pytest.mark.parametrize("switching", ["sign", "sat", "tanh"])
def test_smc_equivalent_control_matches_implementation(
    derivation: str, reading: str, switching: str
) -> None:
    solve = _joint_solution if derivation == "joint" else _sequential_solution
    v_dot_expr, omega_expr = solve(reading)
    law = sp.lambdify(ARGS, [v_dot_expr, omega_expr], "math")
    gains = SlidingModeGains()
    width = 0.3
    options = SlidingModeOptions(
        derivation=derivation, eq24_reading=reading, switching=switching, boundary_layer=width
    )
    switch = {
        "sign": lambda s: float((s > 0) - (s < 0)),
        "sat": lambda s: max(-1.0, min(1.0, s / width)),
        "tanh": lambda s: math.tanh(s / width),
    }[switching]
    for _ in range(N_POINTS):
        xe, ye = RNG.uniform(-2, 2), RNG.uniform(-2, 2)
        te = RNG.uniform(-0.8, 0.8)
        v_r, v_d = RNG.uniform(0.5, 8), RNG.uniform(0.5, 8)
        omega_meas, omega_d = RNG.uniform(-0.5, 0.5), RNG.uniform(-0.5, 0.5)
        accel, yaw_accel = RNG.uniform(-2, 2), RNG.uniform(-0.5, 0.5)
        ref = ReferenceSample(0.0, 0.0, 0.0, v_d, omega_d, accel, yaw_accel)
        out = sliding_mode_law(TrackingError(xe, ye, te), v_r, omega_meas, ref, gains, options)
        assert not out.singularity_guard
        expected = law(
            xe,
            ye,
            te,
            v_r,
            omega_meas,
            v_d,
            omega_d,
            accel,
            yaw_accel,
            gains.k1,
            gains.k2,
            gains.k3,
            gains.Q1,
            gains.P1,
            gains.Q2,
            gains.P2,
            switch(out.s1),
            switch(out.s2),
        )
        assert (out.v_dot, out.omega) == pytest.approx(expected, rel=1e-9, abs=1e-9)
