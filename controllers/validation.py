"""Input checks shared by the controllers: one-line ValueErrors naming the offending field."""

from __future__ import annotations

import math
from collections.abc import Iterable

from core.types import ReferenceSample, VehiclePose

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
