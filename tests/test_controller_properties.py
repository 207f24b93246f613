"""Property tests of both controllers and the registry: V' <= 0, no NaN/inf, reset, errors."""

from __future__ import annotations

import math
import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controllers.lyapunov import LyapunovGains, lyapunov_law
from controllers.registry import (
    INTERNAL_KEYS,
    LAWS,
    Controller,
    default_gains,
    default_options,
    make_controller,
)
from core.error_model import TrackingError, real_frame_error_rates
from core.types import ReferenceSample, VehiclePose

positive_gain = st.floats(1e-3, 1e2)


@settings(max_examples=500)
@given(
    st.floats(-1e3, 1e3),  # xe [m]
    st.floats(-1e3, 1e3),  # ye [m]
    st.floats(-math.pi, math.pi),  # theta_e [rad]
    st.floats(-50.0, 50.0),  # v_d [m/s]
    st.floats(-5.0, 5.0),  # omega_d [rad/s]
    positive_gain,
    positive_gain,
    positive_gain,
)
def test_lyapunov_vdot_nonpositive_in_real_frame(xe, ye, theta_e, v_d, omega_d, k1, k2, k3):
    """Continuous real-frame model (corrected eq. 5) closed by eq. 8: V' = -k1 k2 xe^2 - k3 te^2."""
    gains = LyapunovGains(k1, k2, k3)
    error = TrackingError(xe, ye, theta_e)
    v, omega = lyapunov_law(error, v_d, omega_d, gains)
    rates = real_frame_error_rates(error, v, omega, v_d, omega_d)
    vdot = k2 * (xe * rates.xe_dot + ye * rates.ye_dot) + theta_e * rates.theta_e_dot
    expected = -k1 * k2 * xe * xe - k3 * theta_e * theta_e
    # The cancelling terms (k2 xe omega ye, k2 ye v_d sin te, ...) are up to ~1e10 here, so the
    # identity holds to rounding: ~1e-15 times the largest term magnitude.
    scale = k2 * (abs(xe) + abs(ye)) * (abs(v) + abs(v_d) + abs(omega) * (abs(xe) + abs(ye)))
    scale += abs(theta_e * omega) + abs(theta_e * omega_d) + 1.0
    assert vdot <= 1e-12 * scale
    assert vdot == pytest.approx(expected, abs=1e-12 * scale)


#: Every option value of both laws (and both steering-speed sources).
OPTION_SETS = {
    "lyapunov": [
        {"error_frame": frame, "steering_speed": speed}
        for frame in ("real", "reference")
        for speed in ("measured", "command")
    ],
    "smc": [
        {
            "derivation": derivation,
            "eq24_reading": reading,
            "switching": switching,
            "steering_speed": speed,
        }
        for derivation in ("sequential", "joint")
        for reading in ("printed", "reaching_law")
        for switching in ("sign", "sat", "tanh")
        for speed in ("measured", "command")
    ],
    "lyapunov-scheduled": [{}, {"error_frame": "reference", "lag_compensation": "none"}],
    "smc-scheduled": [{}, {"derivation": "joint", "switching": "sign"}],
    "pure_pursuit": [{}, {"lag_compensation": "predict"}],
    "stanley": [{}, {"reference_point": "shared_path", "yaw_damping": 0.1}],
    "lqr": [{}, {"feedforward_lead": False, "lag_compensation": "predict"}],
    # short horizons: the random-input properties do not depend on N (the default N = 20 is
    # run in the closed-loop tests)
    "mpc": [{"horizon": 4}, {"horizon": 2, "lag_compensation": "predict"}],
}
CONTROLLER_CASES = [(law, options) for law, sets in OPTION_SETS.items() for options in sets]

#: "Huge" but physical-scale-free inputs: positions up to 1e6 m (errors of 1000 km), any yaw
#: (multiples of pi/2 included to hit cos(theta_e) = 0 and v_r + k3 cos(theta_e) = 0), speeds
#: including exactly 0 and reverse. Beyond ~1e150 products overflow; that raises ValueError.
coordinate = st.one_of(st.floats(-1e6, 1e6), st.just(0.0))
angle = st.one_of(
    st.floats(-100.0, 100.0), st.sampled_from([0.0, math.pi / 2, -math.pi / 2, math.pi])
)
speed = st.one_of(st.floats(-5.0, 60.0), st.sampled_from([0.0, 1.0, 2.55]))
rate = st.floats(-20.0, 20.0)
pose_strategy = st.builds(VehiclePose, coordinate, coordinate, angle, speed, rate, rate)
reference_strategy = st.builds(
    ReferenceSample, coordinate, coordinate, angle, speed, rate, rate, rate
)


def _assert_sane(controller: Controller, command, options: dict[str, object]) -> None:
    steering_max = default_options(controller.law)["steering_max"]
    assert math.isfinite(command.steering_angle) and math.isfinite(command.speed)
    assert abs(command.steering_angle) <= steering_max
    assert 0.0 <= command.speed <= 25.0
    internals = controller.internals
    assert set(INTERNAL_KEYS) <= set(internals)
    assert all(math.isfinite(value) for value in internals.values())
    assert 0 <= int(internals["status"]) < 128 and internals["status"] == int(internals["status"])


@pytest.mark.parametrize(("law", "options"), CONTROLLER_CASES)
@settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(
    poses=st.lists(pose_strategy, min_size=1, max_size=3),
    reference=reference_strategy,
    dt=st.floats(1e-3, 1.0),
)
def test_no_nan_or_inf_on_finite_inputs(law, options, poses, reference, dt) -> None:
    controller = make_controller(law, options=options)
    for pose in poses:
        _assert_sane(controller, controller.step(pose, reference, dt), options)


@pytest.mark.parametrize(("law", "options"), CONTROLLER_CASES)
def test_singular_points_are_finite(law, options) -> None:
    """Hand-picked singularities: v = 0, cos(theta_e) = 0, v_r + k3 cos(theta_e) = 0, theta_e =
    pi, huge errors."""
    reference = ReferenceSample(0.0, 0.0, 0.0, 2.0, 0.3, 1.0, 0.5)
    k3 = 2.55
    for pose in (
        VehiclePose(0.0, 0.0, 0.0, 0.0),
        VehiclePose(0.0, 1.0, math.pi / 2, 0.0),
        VehiclePose(0.0, 1.0, -math.pi / 2, 1.0),
        VehiclePose(0.0, 0.0, math.acos(-1.0 / k3), 1.0),
        VehiclePose(0.0, 0.0, math.pi, 2.0),
        VehiclePose(1e6, -1e6, 3.0, 25.0, 5.0),
    ):
        controller = make_controller(law, options=options)
        _assert_sane(controller, controller.step(pose, reference, 0.1), options)


@pytest.mark.parametrize("field", ["x", "yaw", "speed", "yaw_rate"])
@pytest.mark.parametrize("law", list(LAWS))
def test_non_finite_input_is_rejected(law: str, field: str) -> None:
    values = {"x": 0.0, "y": 0.0, "yaw": 0.0, "speed": 1.0, "yaw_rate": 0.0}
    values[field] = math.nan
    controller = make_controller(law)
    with pytest.raises(ValueError, match=re.escape(f"measurement.{field}")):
        controller.step(VehiclePose(**values), ReferenceSample(0, 0, 0, 1, 0), 0.1)
    with pytest.raises(ValueError, match="dt"):
        controller.step(VehiclePose(0, 0, 0, 1), ReferenceSample(0, 0, 0, 1, 0), 0.0)
    with pytest.raises(ValueError, match=re.escape("reference.accel")):
        controller.step(VehiclePose(0, 0, 0, 1), ReferenceSample(0, 0, 0, 1, 0, math.inf), 0.1)


def _drive(controller: Controller) -> list[tuple[float, ...]]:
    """A fixed 30-sample input sequence (car starting off the path, speeding up)."""
    outputs = []
    for k in range(30):
        t = 0.1 * k
        reference = ReferenceSample(2.0 * t, 0.0, 0.0, 2.0, 0.05, 0.2, 0.0, t)
        pose = VehiclePose(1.5 * t - 0.5, 0.8 - 0.02 * k, 0.2 - 0.005 * k, 1.0 + 0.05 * k, 0.01)
        command = controller.step(pose, reference, 0.1)
        internals = controller.internals
        outputs.append((command.steering_angle, command.speed, *internals.values()))
    return outputs


@pytest.mark.parametrize(("law", "options"), CONTROLLER_CASES)
def test_reset_restores_fresh_state(law, options) -> None:
    fresh = make_controller(law, options=options)
    reused = make_controller(law, options=options)
    _drive(reused)
    reused.reset()
    assert reused.internals == make_controller(law, options=options).internals
    assert _drive(reused) == _drive(fresh)


@pytest.mark.parametrize("law", list(LAWS))
def test_registry_builds_protocol_objects_with_paper_defaults(law: str) -> None:
    controller = make_controller(law)
    assert isinstance(controller, Controller)
    assert controller.law == law
    paper = {
        "lyapunov": {"k1": 0.9, "k2": 1.1, "k3": 3.0},
        "smc": {"k1": 0.22, "k2": 2.0, "k3": 2.55, "P1": 0.48, "Q1": 0.048, "P2": 3.7, "Q2": 0.3},
    }
    paper["lyapunov-scheduled"], paper["smc-scheduled"] = paper["lyapunov"], paper["smc"]
    if law in paper:
        assert default_gains(law) == paper[law]
    assert all(value > 0 for value in default_gains(law).values())
    assert set(controller.internals) == set(INTERNAL_KEYS)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"law": "pid"}, "unknown control law 'pid'"),
        ({"law": "smc", "gains": {"K1": 1.0}}, "unknown gain 'K1'"),
        ({"law": "lyapunov", "gains": {"k2": 0.0}}, "gain k2 must be > 0"),
        ({"law": "smc", "gains": {"P2": -3.7}}, "gain P2 must be > 0"),
        ({"law": "smc", "gains": {"Q1": math.nan}}, "gain Q1 must be finite"),
        ({"law": "lyapunov", "options": {"frame": "real"}}, "unknown option 'frame'"),
        ({"law": "lyapunov", "options": {"error_frame": "road"}}, "option error_frame"),
        ({"law": "smc", "options": {"switching": "sgn"}}, "option switching"),
        ({"law": "smc", "options": {"boundary_layer": 0.0}}, "option boundary_layer"),
        ({"law": "smc", "options": {"speed_max": -1.0}}, "option speed_max"),
        ({"law": "smc", "wheelbase": 0.0}, "wheelbase must be > 0"),
    ],
)
def test_registry_rejects_bad_parameters(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message) as raised:
        make_controller(**kwargs)
    assert "\n" not in str(raised.value)
