"""Every gain and option of the baselines and of the lag-compensation wrapper: the one-line
message of each bad value, the boundary of each check, and the float each accepted value is
stored as. The kinds are written here from the dataclasses' docstrings and docs/controllers.md
("gains must be finite and > 0"), not read back from the code (docs/testing.md, mutation
testing)."""

from __future__ import annotations

import math

import pytest

from controllers.lag_compensation import LagCompensationOptions
from controllers.lqr import LqrGains, LqrOptions
from controllers.lyapunov import LyapunovOptions
from controllers.mpc import MpcGains, MpcOptions
from controllers.pure_pursuit import PurePursuitGains, PurePursuitOptions
from controllers.sliding_mode import SlidingModeOptions
from controllers.stanley import StanleyGains, StanleyOptions

POSITIVE, NON_NEGATIVE, FINITE = "positive", "non_negative", "finite"

#: (dataclass, message prefix, {field: kind})
SPEC: list[tuple[type, str, dict[str, str]]] = [
    (PurePursuitGains, "gain", dict.fromkeys(("lookahead_gain", "lookahead_min", "k_speed"),
                                             POSITIVE)),
    (PurePursuitOptions, "option", {"lookahead_max": POSITIVE, "steering_max": POSITIVE,
                                    "speed_min": FINITE, "speed_max": FINITE,
                                    "accel_feedforward": NON_NEGATIVE}),
    (StanleyGains, "gain", dict.fromkeys(("k", "k_soft", "k_speed"), POSITIVE)),
    (StanleyOptions, "option", {"yaw_damping": NON_NEGATIVE, "steering_max": POSITIVE,
                                "speed_min": FINITE, "speed_max": FINITE,
                                "accel_feedforward": NON_NEGATIVE}),
    (LqrGains, "gain", dict.fromkeys(("q_lateral", "q_heading", "q_steering", "r_steering",
                                      "k_speed"), POSITIVE)),
    (LqrOptions, "option", {"steering_lag": POSITIVE, "schedule_speed_min": POSITIVE,
                            "schedule_speed_max": POSITIVE, "steering_max": POSITIVE,
                            "speed_min": FINITE, "speed_max": FINITE,
                            "accel_feedforward": NON_NEGATIVE}),
    (MpcGains, "gain", dict.fromkeys(("q_long", "q_lat", "q_heading", "r_steering", "r_speed",
                                      "r_steering_rate", "r_accel", "terminal_weight"),
                                     POSITIVE)),
    (MpcOptions, "option", {"steering_lag": POSITIVE, "speed_lag": POSITIVE,
                            "steering_max": POSITIVE, "steering_rate_max": POSITIVE,
                            "accel_max": POSITIVE, "decel_max": POSITIVE, "eps": POSITIVE,
                            "preview_extrapolation": NON_NEGATIVE,
                            "model_speed_min": NON_NEGATIVE,
                            "speed_min": FINITE, "speed_max": FINITE}),
    (LagCompensationOptions, "option", {"lag_tau": POSITIVE, "lag_delay": NON_NEGATIVE}),
    # the paper's laws: their schedule / integral options and limits (docs/controllers.md)
    (LyapunovOptions, "option", {"integral_pole": NON_NEGATIVE, "integral_limit": POSITIVE,
                                 "natural_frequency": POSITIVE, "damping": POSITIVE,
                                 "schedule_speed_min": POSITIVE, "accel_feedforward": NON_NEGATIVE,
                                 "steering_max": POSITIVE, "guard_speed": POSITIVE,
                                 "speed_min": FINITE, "speed_max": FINITE}),
    (SlidingModeOptions, "option", {"integral_gain": NON_NEGATIVE, "integral_limit": POSITIVE,
                                    "surface_rate": POSITIVE, "heading_ratio": POSITIVE,
                                    "schedule_speed_min": POSITIVE, "boundary_layer": POSITIVE,
                                    "steering_max": POSITIVE, "guard_speed": POSITIVE,
                                    "denominator_min": POSITIVE,
                                    "speed_min": FINITE, "speed_max": FINITE}),
]  # fmt: skip

CASES = [(cls, prefix, name, kind) for cls, prefix, fields in SPEC for name, kind in fields.items()]
IDS = [f"{cls.__name__}.{name}" for cls, _, name, _ in CASES]


@pytest.mark.parametrize(("cls", "prefix", "name", "kind"), CASES, ids=IDS)
def test_each_parameter_rejects_bad_values_with_its_own_message(cls, prefix, name, kind) -> None:
    label = f"{prefix} {name}"
    with pytest.raises(ValueError, match=rf"^{label} must be finite, got nan$"):
        cls(**{name: math.nan})
    with pytest.raises(ValueError, match=rf"^{label} must be a number, got 'x'$"):
        cls(**{name: "x"})
    if kind == POSITIVE:
        with pytest.raises(ValueError, match=rf"^{label} must be > 0, got 0.0$"):
            cls(**{name: 0})
        with pytest.raises(ValueError, match=rf"^{label} must be > 0, got -1.5$"):
            cls(**{name: -1.5})
    elif kind == NON_NEGATIVE:
        with pytest.raises(ValueError, match=rf"^{label} must be >= 0, got -0.25$"):
            cls(**{name: -0.25})
        zero = getattr(cls(**{name: 0}), name)
        assert zero == 0.0 and type(zero) is float


@pytest.mark.parametrize(("cls", "prefix", "name", "kind"), CASES, ids=IDS)
def test_each_accepted_parameter_is_stored_as_a_float(cls, prefix, name, kind) -> None:
    """An int from a gains file (3) becomes 3.0: the CAN codec and the run log take floats."""
    value = 3 if name != "speed_min" else -3
    stored = getattr(cls(**{name: value}), name)
    assert stored == float(value) and type(stored) is float
    small = getattr(cls(**{name: 0.75}), name)  # any value > 0 passes (no hidden floor)
    assert small == 0.75


@pytest.mark.parametrize("cls", [PurePursuitOptions, StanleyOptions, LqrOptions, MpcOptions])
def test_speed_max_must_exceed_speed_min(cls) -> None:
    with pytest.raises(ValueError, match=r"^option speed_max \(5.0\) must be > speed_min$"):
        cls(speed_min=5.0, speed_max=5.0)
    with pytest.raises(ValueError, match=r"^option speed_max \(4.0\) must be > speed_min$"):
        cls(speed_min=5.0, speed_max=4.0)
    assert cls(speed_min=5.0, speed_max=5.001).speed_max == 5.001
    assert cls(speed_min=-2.0, speed_max=-1.0).speed_min == -2.0  # reversing allowed


def test_lqr_schedule_range_must_be_increasing() -> None:
    message = r"^option schedule_speed_max must be > schedule_speed_min$"
    with pytest.raises(ValueError, match=message):
        LqrOptions(schedule_speed_min=3.0, schedule_speed_max=3.0)
    with pytest.raises(ValueError, match=message):
        LqrOptions(schedule_speed_min=3.0, schedule_speed_max=2.0)
    assert LqrOptions(schedule_speed_min=3.0, schedule_speed_max=3.5).schedule_speed_max == 3.5


def test_lqr_feedforward_lead_is_a_bool() -> None:
    for bad, shown in ((1, "1"), ("true", "'true'"), (None, "None")):
        with pytest.raises(ValueError, match=rf"^option feedforward_lead must be true or "
                                             rf"false, got {shown}$"):  # fmt: skip
            LqrOptions(feedforward_lead=bad)
    assert LqrOptions(feedforward_lead=False).feedforward_lead is False


@pytest.mark.parametrize("name", ["horizon", "max_iter"])
def test_mpc_integer_options(name: str) -> None:
    for bad, shown in ((0, "0"), (-3, "-3"), (True, "True"), (2.0, "2.0"), ("5", "'5'")):
        with pytest.raises(ValueError, match=rf"^option {name} must be an integer >= 1, "
                                             rf"got {shown}$"):  # fmt: skip
            MpcOptions(**{name: bad})
    assert getattr(MpcOptions(**{name: 1}), name) == 1


@pytest.mark.parametrize(("cls", "name", "choices"), [
    (StanleyOptions, "reference_point", "front_image, shared_path"),
    (LagCompensationOptions, "lag_compensation", "none, predict"),
    (LyapunovOptions, "schedule", "none, speed"),
    (SlidingModeOptions, "schedule", "none, speed"),
])  # fmt: skip
def test_choice_options_name_the_choices(cls, name: str, choices: str) -> None:
    with pytest.raises(ValueError, match=rf"^option {name} must be one of {choices}; "
                                         rf"got 'front'$"):  # fmt: skip
        cls(**{name: "front"})
    for choice in choices.split(", "):
        assert getattr(cls(**{name: choice}), name) == choice
