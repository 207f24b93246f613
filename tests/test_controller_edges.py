"""Edges of the laws that closed-loop runs do not pin: input checks and their one-line
messages, boundaries of the safeguards, status bits that combine, the v_c integrator's memory,
defaults that the paper fixes. Written against surviving mutants (docs/testing.md)."""

from __future__ import annotations

import math

import pytest

from controllers.lyapunov import LyapunovController, LyapunovGains, LyapunovOptions
from controllers.registry import INTERNAL_KEYS, LAWS, make_controller
from controllers.sliding_mode import (
    SlidingModeController,
    SlidingModeGains,
    SlidingModeOptions,
    _floor_magnitude,
    sliding_mode_law,
)
from controllers.steering import steering_from_yaw_rate, yaw_rate_from_steering
from controllers.validation import check_choice, check_finite, check_outputs_finite
from core.error_model import ErrorRates, reference_frame_errors
from core.status import ControllerStatus
from core.types import ReferenceSample, VehiclePose

CONTROLLERS = (LyapunovController, SlidingModeController)
OPTIONS = {LyapunovController: LyapunovOptions, SlidingModeController: SlidingModeOptions}


def reference(x: float = 0.0, y: float = 0.0, speed: float = 2.0) -> ReferenceSample:
    return ReferenceSample(x=x, y=y, yaw=0.0, speed=speed, yaw_rate=0.0, accel=0.0, yaw_accel=0.0)


def pose(x: float = 0.0, y: float = 0.0, yaw: float = 0.0, speed: float = 2.0) -> VehiclePose:
    return VehiclePose(x=x, y=y, yaw=yaw, speed=speed)


# --- the kinematic bicycle's yaw rate and eq. 25 ---------------------------------------------


def test_yaw_rate_from_steering_is_v_tan_phi_over_l() -> None:
    assert yaw_rate_from_steering(0.2, 3.0, 1.5) == pytest.approx(3.0 * math.tan(0.2) / 1.5)
    assert yaw_rate_from_steering(-0.1, 2.0, 2.5) == pytest.approx(2.0 * math.tan(-0.1) / 2.5)


def test_speed_guard_acts_strictly_below_the_guard_speed() -> None:
    at = steering_from_yaw_rate(0.1, 0.5, 2.0, guard_speed=0.5)
    below = steering_from_yaw_rate(0.1, 0.4999, 2.0, guard_speed=0.5)
    assert not at.speed_guard_active and below.speed_guard_active
    assert below.steering_angle == pytest.approx(math.atan(2.0 * 0.1 / 0.5))


def test_saturation_flags_only_beyond_the_limit() -> None:
    limit = math.atan(2.0 * 0.5 / 2.0)  # exactly the steering this yaw rate asks for
    at = steering_from_yaw_rate(0.5, 2.0, 2.0, steering_max=limit)
    beyond = steering_from_yaw_rate(0.5, 2.0, 2.0, steering_max=limit * 0.99)
    assert not at.saturated and at.steering_angle == limit
    assert beyond.saturated and beyond.steering_angle == limit * 0.99


# --- construction: defaults, gains, messages ----------------------------------------------------


@pytest.mark.parametrize("cls", CONTROLLERS)
def test_the_default_wheelbase_is_the_cvc_cars(cls: type) -> None:
    assert cls().wheelbase == 1.794
    assert make_controller(cls.law).wheelbase == 1.794  # type: ignore[attr-defined]


@pytest.mark.parametrize("cls", CONTROLLERS)
def test_a_bad_wheelbase_is_named(cls: type) -> None:
    with pytest.raises(ValueError, match=r"^wheelbase must be > 0, got -1.0$"):
        cls(wheelbase=-1.0)


def test_given_gains_are_used() -> None:
    gains = LyapunovGains(k1=2.0)
    controller = LyapunovController(gains=gains)
    assert controller.gains is gains
    base = LyapunovController().step(pose(x=-1.0), reference(), 0.1)
    tuned = controller.step(pose(x=-1.0), reference(), 0.1)
    assert base.speed == pytest.approx(2.0 + 0.9)  # v = vd cos(te) - k1 xe with xe = -1
    assert tuned.speed == pytest.approx(2.0 + 2.0)


def test_given_smc_gains_are_used() -> None:
    gains = SlidingModeGains(Q2=3.0)
    controller = SlidingModeController(gains=gains)
    assert controller.gains is gains
    base = SlidingModeController().step(pose(y=-0.01), reference(), 0.1)
    tuned = controller.step(pose(y=-0.01), reference(), 0.1)
    assert tuned != base


@pytest.mark.parametrize("cls", CONTROLLERS)
def test_internals_start_and_reset_at_zero(cls: type) -> None:
    controller = cls()
    zeros = dict.fromkeys(INTERNAL_KEYS, 0.0)
    assert controller.internals == zeros
    controller.step(pose(y=0.3, yaw=0.1), reference(), 0.1)
    assert controller.internals != zeros
    controller.reset()
    assert controller.internals == zeros
    assert all(type(value) is float for value in controller.internals.values())


CHOICE_OPTIONS = [(LyapunovOptions, "error_frame"), (LyapunovOptions, "steering_speed")] + [
    (SlidingModeOptions, name)
    for name in ("derivation", "eq24_reading", "switching", "steering_speed")
]
POSITIVE_OPTIONS = [(LyapunovOptions, "steering_max"), (LyapunovOptions, "guard_speed")] + [
    (SlidingModeOptions, name)
    for name in ("boundary_layer", "steering_max", "guard_speed", "denominator_min", "cos_min")
]


@pytest.mark.parametrize(("options", "name"), CHOICE_OPTIONS)
def test_every_choice_option_names_itself(options: type, name: str) -> None:
    with pytest.raises(ValueError, match=rf"^option {name} must be one of [a-z_]+(, [a-z_]+)+; "
                                         r"got 'bogus'$"):  # fmt: skip
        options(**{name: "bogus"})


@pytest.mark.parametrize(("options", "name"), POSITIVE_OPTIONS)
def test_every_positive_option_names_itself(options: type, name: str) -> None:
    with pytest.raises(ValueError, match=rf"^option {name} must be > 0, got -2.0$"):
        options(**{name: -2.0})
    with pytest.raises(ValueError, match=rf"^option {name} must be a number, got 'x'$"):
        options(**{name: "x"})


@pytest.mark.parametrize("cls", CONTROLLERS)
def test_speed_limits_are_named(cls: type) -> None:
    options = OPTIONS[cls]
    with pytest.raises(ValueError, match=r"^option speed_min must be finite, got nan$"):
        options(speed_min=math.nan)
    with pytest.raises(ValueError, match=r"^option speed_max \(1.0\) must be > speed_min"):
        options(speed_min=2.0, speed_max=1.0)
    with pytest.raises(ValueError, match=r"^option speed_max \(2.0\) must be > speed_min"):
        options(speed_min=2.0, speed_max=2.0)


def test_cos_min_must_be_below_one() -> None:
    with pytest.raises(ValueError, match=r"^option cos_min must be < 1, got 1.0$"):
        SlidingModeOptions(cos_min=1.0)


def test_registry_messages_name_the_law_and_the_choices() -> None:
    with pytest.raises(ValueError, match="^unknown control law 'pid'; choose one of "
                                         + ", ".join(LAWS) + "$"):  # fmt: skip
        make_controller("pid")
    with pytest.raises(ValueError, match=r"^unknown gain 'k9' for law 'lyapunov'; "
                                         r"valid: k1, k2, k3$"):  # fmt: skip
        make_controller("lyapunov", gains={"k9": 1.0})
    with pytest.raises(ValueError, match=r"^unknown option 'nope' for law 'smc'; valid: "
                                         r"derivation, eq24_reading, "):  # fmt: skip
        make_controller("smc", options={"nope": 1})


def test_validation_messages() -> None:
    with pytest.raises(ValueError, match=r"^gain k1 must be a number, got True$"):
        check_finite("gain k1", True)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^gain k1 must be a number, got \[1\]$"):
        check_finite("gain k1", [1])  # type: ignore[arg-type]
    assert check_choice("option x", "b", ("a", "b")) == "b"
    with pytest.raises(ValueError, match=r"^option x must be one of a, b; got 'c'$"):
        check_choice("option x", "c", ("a", "b"))
    with pytest.raises(ValueError, match=r"^smc: s1 overflowed to inf; inputs are out of range$"):
        check_outputs_finite("smc", {"xe": 1.0, "s1": math.inf})


@pytest.mark.parametrize("cls", CONTROLLERS)
def test_an_overflow_names_the_law(cls: type) -> None:
    with pytest.raises(ValueError, match=rf"^{cls.law}: \w+ overflowed to"):  # type: ignore[attr-defined]
        cls().step(pose(x=1e308, y=-1e308), reference(x=-1e308, y=1e308), 0.1)


# --- status bits combine ------------------------------------------------------------------------


def test_lyapunov_status_bits_combine() -> None:
    options = LyapunovOptions(speed_max=1.0, guard_speed=0.5)
    controller = LyapunovController(options=options)
    controller.step(pose(y=-3.0, speed=0.1), reference(speed=3.0), 0.1)  # far right, slow
    status = ControllerStatus(int(controller.internals["status"]))
    assert status == (ControllerStatus.SPEED_ANTI_WINDUP | ControllerStatus.SPEED_GUARD
                      | ControllerStatus.STEERING_SATURATED)  # fmt: skip


def test_smc_status_bits_combine() -> None:
    options = SlidingModeOptions(speed_max=1.0, guard_speed=0.5)
    controller = SlidingModeController(options=options)
    controller.step(pose(y=-3.0, yaw=1.5, speed=0.1), reference(speed=3.0), 0.1)
    status = ControllerStatus(int(controller.internals["status"]))
    assert ControllerStatus.SPEED_GUARD in status and ControllerStatus.STEERING_SATURATED in status
    assert ControllerStatus.SINGULARITY_GUARD in status  # cos(theta_e) near 0


def test_lyapunov_guard_speed_option_is_used() -> None:
    slow = pose(y=-0.1, speed=0.8)
    default = LyapunovController().step(slow, reference(), 0.1)
    options = LyapunovOptions(guard_speed=1.0)
    guarded = LyapunovController(options=options).step(slow, reference(), 0.1)
    assert guarded.steering_angle != default.steering_angle


def test_smc_guard_speed_option_is_used() -> None:
    slow = pose(y=-0.01, speed=0.8)
    smooth = SlidingModeOptions(switching="sat")
    default = SlidingModeController(options=smooth).step(slow, reference(), 0.1)
    options = SlidingModeOptions(switching="sat", guard_speed=1.0)
    guarded = SlidingModeController(options=options).step(slow, reference(), 0.1)
    assert abs(default.steering_angle) < math.radians(20.0)  # neither saturates
    assert guarded.steering_angle != default.steering_angle


# --- the SMC's v_c integrator and singularity floors ----------------------------------------


def test_smc_integrates_v_c_across_steps() -> None:
    """v_c(k+1) = v_c(k) + v_c' dt: the integrator remembers, it is not re-seeded each step."""
    controller = SlidingModeController()
    measured = pose(x=-0.5, speed=1.0)
    first = controller.step(measured, reference(speed=3.0), 0.1)
    second = controller.step(measured, reference(speed=3.0), 0.1)
    assert controller.speed_integrator == second.speed
    fresh = SlidingModeController().step(measured, reference(speed=3.0), 0.1)
    assert first.speed == fresh.speed and second.speed != first.speed


def test_smc_steering_speed_command_uses_v_c() -> None:
    measured = pose(y=-0.01, speed=1.0)
    smooth = SlidingModeOptions(switching="sat")
    by_measured = SlidingModeController(options=smooth).step(measured, reference(speed=3.0), 0.1)
    assert abs(by_measured.steering_angle) < math.radians(20.0)
    options = SlidingModeOptions(switching="sat", steering_speed="command")
    by_command = SlidingModeController(options=options).step(measured, reference(speed=3.0), 0.1)
    assert by_command.steering_angle != by_measured.steering_angle


@pytest.mark.parametrize(
    ("value", "expected"),
    [(0.5, (0.5, False)), (0.7, (0.7, False)), (-0.7, (-0.7, False)), (0.2, (0.5, True)),
     (-0.2, (-0.5, True)), (0.0, (0.5, True)), (-0.0, (0.5, True))],
)  # fmt: skip
def test_floor_magnitude_keeps_the_sign(value: float, expected: tuple[float, bool]) -> None:
    result = _floor_magnitude(value, 0.5)
    assert result == expected and math.copysign(1.0, result[0]) == math.copysign(1.0, expected[0])


def test_the_law_returns_its_error_rates() -> None:
    error = reference_frame_errors(pose(y=0.1), reference())
    out = sliding_mode_law(error, 2.0, 0.0, reference(), SlidingModeController().gains,
                           SlidingModeOptions())  # fmt: skip
    assert isinstance(out.rates, ErrorRates)
    assert out.rates.ye_dot == pytest.approx(0.0, abs=1e-12)  # eq. 4: -wd xe + vr sin(te)


# --- the lateral integrals and the speed feed-forward of the scheduled variants ----------------


def test_paper_lyapunov_law_has_no_memory() -> None:
    """schedule=none (the paper's eq. 8): the same inputs give the same command every step."""
    law = LyapunovController()
    first = law.step(pose(y=0.02), reference(), 0.1)
    assert not int(law.internals["status"])  # unsaturated: an integral would not be held
    assert law.step(pose(y=0.02), reference(), 0.1) == first


def test_lyapunov_integral_term_is_ki_vd_times_the_ye_integral() -> None:
    """integral_pole p = 1 at v_d = 5 m/s: ki = wn^2 p / v^2 = 6.25 / 25 = 0.25; one step of
    ye = 0.2 m integrates 0.02 m s, so omega drops by ki v_d 0.02 = 0.025 rad/s."""
    law = LyapunovController(options=LyapunovOptions(schedule="speed", integral_pole=1.0))
    law.step(pose(y=0.2, speed=5.0), reference(speed=5.0), 0.1)
    first = law.internals["omega_cmd"]
    law.step(pose(y=0.2, speed=5.0), reference(speed=5.0), 0.1)
    assert law.internals["omega_cmd"] == pytest.approx(first - 0.25 * 5.0 * 0.02, abs=1e-12)


def test_lyapunov_speed_feedforward_adds_tau_vd_dot() -> None:
    ref = ReferenceSample(0.0, 0.0, 0.0, 4.0, 0.0, accel=1.5)
    plain = LyapunovController().step(pose(x=-0.2, speed=4.0), ref, 0.1).speed
    law = LyapunovController(options=LyapunovOptions(accel_feedforward=0.1))
    assert law.step(pose(x=-0.2, speed=4.0), ref, 0.1).speed == pytest.approx(plain + 0.15)
    assert plain == pytest.approx(4.0 + LyapunovGains().k1 * 0.2)  # eq. 8: v_d - k1 xe


def test_smc_integral_enters_s2_and_b2_with_its_gain() -> None:
    """kI = 0.5: s2 += kI z; with theta_e = 0 the b2 term kI ye changes omega by
    -kI ye / (v_r + k3) (sequential derivation), nothing else (b2's other terms stay: the
    reference's yaw acceleration times xe)."""
    gains, ye = SlidingModeGains(), 0.2
    options = SlidingModeOptions(integral_gain=0.5)
    ref = ReferenceSample(0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.5)
    error = reference_frame_errors(pose(x=-0.3, y=ye, speed=3.0), ref)
    base = sliding_mode_law(error, 3.0, 0.0, ref, gains, SlidingModeOptions())
    zero = sliding_mode_law(error, 3.0, 0.0, ref, gains, options, 0.0)
    assert sliding_mode_law(error, 3.0, 0.0, ref, gains, options) == zero
    assert zero.s2 == base.s2 and zero.v_dot == base.v_dot
    assert zero.omega == pytest.approx(base.omega - 0.5 * ye / (3.0 + gains.k3), abs=1e-12)
    held = sliding_mode_law(error, 3.0, 0.0, ref, gains, options, 0.3)
    assert held.s2 == pytest.approx(base.s2 + 0.5 * 0.3, abs=1e-12)


def test_smc_controller_integrates_ye_into_s2() -> None:
    law = SlidingModeController(options=SlidingModeOptions(integral_gain=0.5))
    law.step(pose(y=0.2), reference(), 0.1)
    first = law.internals["s2"]
    law.step(pose(y=0.2), reference(), 0.1)
    assert law.internals["s2"] == pytest.approx(first + 0.5 * 0.2 * 0.1, abs=1e-12)
