"""Input checks shared by the controllers: one-line ValueErrors naming the offending field."""

from __future__ import annotations

import math
from collections.abc import Iterable

from core.controller import INTERNAL_KEYS
from core.types import Command, ReferenceSample, VehiclePose

_POSE_FIELDS = ("x", "y", "yaw", "speed", "yaw_rate", "steering_angle")
_REFERENCE_FIELDS = ("x", "y", "yaw", "speed", "yaw_rate", "accel", "yaw_accel")


def check_finite(name: str, value: float) -> float:
    """Return value as float; ValueError if it is not a finite real number (bools rejected)."""
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {number}")
    return number


def check_positive(name: str, value: float) -> float:
    """Return value as float; ValueError unless it is finite and > 0."""
    number = check_finite(name, value)
    if number <= 0.0:
        raise ValueError(f"{name} must be > 0, got {number}")
    return number


def check_non_negative(name: str, value: float) -> float:
    """Return value as float; ValueError unless it is finite and >= 0."""
    number = check_finite(name, value)
    if number < 0.0:
        raise ValueError(f"{name} must be >= 0, got {number}")
    return number


def check_choice(name: str, value: object, choices: Iterable[str]) -> str:
    """Return value; ValueError unless it is one of choices."""
    allowed = tuple(choices)
    if value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(allowed)}; got {value!r}")
    return str(value)


def check_step_inputs(measurement: VehiclePose, reference: ReferenceSample, dt: float) -> None:
    """ValueError if any field of the measurement or reference, or dt, is non-finite (dt > 0)."""
    for field in _POSE_FIELDS:
        value = getattr(measurement, field)
        if not math.isfinite(value):
            raise ValueError(f"measurement.{field} must be finite, got {value}")
    for field in _REFERENCE_FIELDS:
        value = getattr(reference, field)
        if not math.isfinite(value):
            raise ValueError(f"reference.{field} must be finite, got {value}")
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be finite and > 0, got {dt}")


def check_outputs_finite(law: str, values: dict[str, float]) -> None:
    """ValueError if a controller produced a non-finite value (inputs beyond ~1e150 overflow)."""
    for name, value in values.items():
        if not math.isfinite(value):
            raise ValueError(f"{law}: {name} overflowed to {value}; inputs are out of range")


class CheckedController:
    """A plug-in law with its outputs checked each step: a finite Command, finite internals.

    Missing INTERNAL_KEYS are reported as 0.0 (a law without sliding surfaces leaves s1, s2
    out); a non-finite command or internal raises ValueError naming the law, so the run stops
    with a one-line error and its partial run folder.
    """

    def __init__(self, inner: object, law: str) -> None:
        self.inner = inner
        self.law = law

    def reset(self) -> None:
        self.inner.reset()  # type: ignore[attr-defined]

    @property
    def internals(self) -> dict[str, float]:
        raw = getattr(self.inner, "internals", None) or {}
        out = {}
        for key in INTERNAL_KEYS:
            value = raw.get(key, 0.0)
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"law {self.law!r}: internals[{key!r}] is not a number: "
                                 f"{value!r}") from None  # fmt: skip
            if not math.isfinite(number):
                raise ValueError(f"law {self.law!r}: internals[{key!r}] is {number}")
            out[key] = number
        return out

    def __getattr__(self, name: str) -> object:
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def step(self, measurement: VehiclePose, reference: ReferenceSample, dt: float) -> Command:
        command = self.inner.step(measurement, reference, dt)  # type: ignore[attr-defined]
        if not isinstance(command, Command):
            raise ValueError(f"law {self.law!r} returned {type(command).__name__}, not a Command")
        for name in ("steering_angle", "speed"):
            value = getattr(command, name)
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise ValueError(f"law {self.law!r} returned a non-finite {name}: {value!r}")
        self.internals  # noqa: B018  (checked now, not only when the log reads it)
        return Command(float(command.steering_angle), float(command.speed))


def checked_controller(controller: object, law: str) -> CheckedController:
    """Wrap a plug-in's controller (see :class:`CheckedController`)."""
    return CheckedController(controller, law)
