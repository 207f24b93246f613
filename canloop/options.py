"""Parsing of repeated ``NAME=VALUE`` command-line options (gains, controller options, plant
parameters) into typed values, with one-line errors."""

from __future__ import annotations

import math
from collections.abc import Sequence

from core.errors import CanloopError


def parse_value(text: str) -> float | int | bool | str:
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    try:
        return int(lowered)
    except ValueError:
        pass
    try:
        value = float(lowered)
    except ValueError:
        return text.strip()
    if not math.isfinite(value):
        raise CanloopError(f"value {text!r} is not finite")
    return value


Value = float | int | bool | str


def parse_assignments(items: Sequence[str] | None, what: str) -> dict[str, Value]:
    """``["k1=0.5", "frame=real"]`` -> ``{"k1": 0.5, "frame": "real"}``."""
    result: dict[str, Value] = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise CanloopError(f"bad {what} {item!r}: expected NAME=VALUE")
        try:
            result[name.strip()] = parse_value(value)
        except CanloopError as error:
            raise CanloopError(f"{what} {name.strip()}: {error}") from None
    return result


def numeric(values: dict[str, Value], what: str) -> dict[str, float]:
    out = {}
    for name, value in values.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise CanloopError(f"{what} {name} must be a number, got {value!r}")
        out[name] = float(value)
    return out
