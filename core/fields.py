"""Field-by-field checks of a parsed TOML document, shared by the scenario loader and the study
spec: each returns the value it checked or raises one CanloopError naming ``where: field``."""

from __future__ import annotations

import math
from typing import Any

from core.errors import CanloopError


def describe(value: object) -> str:
    """Short description of a TOML value for error messages (``an integer 3``, ``a table``)."""
    names = {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
             list: "an array", dict: "a table"}
    kind = names.get(type(value), type(value).__name__)
    if isinstance(value, bool):
        return f"{kind} ({str(value).lower()})"
    if isinstance(value, str | int | float):
        return f"{kind} {value!r}"
    return kind


class FieldChecks:
    """The generic checks; ``where`` (a file name) starts every error message."""

    def __init__(self, where: object) -> None:
        self.where = where

    def fail(self, key: str, problem: str) -> CanloopError:
        return CanloopError(f"{self.where}: {key}: {problem}")

    def table(self, value: object, key: str, allowed: tuple[str, ...] | None) -> dict[str, Any]:
        """A TOML table whose keys are all in ``allowed`` (None: any key)."""
        if not isinstance(value, dict):
            raise self.fail(key, f"must be a table, got {describe(value)}")
        if allowed is not None:
            for name in value:
                if name not in allowed:
                    raise self.fail(f"{key}.{name}" if key else name,
                                    f"unknown field (expected one of {', '.join(allowed)})")
        return value

    def number(self, value: object, key: str, *, minimum: float | None = None,
               positive: bool = False) -> float:  # fmt: skip
        """A finite int or float (not a boolean), as a float; > 0 or >= ``minimum`` if asked."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"must be a number, got {describe(value)}")
        number = float(value)
        if not math.isfinite(number):
            raise self.fail(key, f"must be finite, got {number}")
        if positive and number <= 0.0:
            raise self.fail(key, f"must be > 0, got {value}")
        if minimum is not None and number < minimum:
            raise self.fail(key, f"must be >= {minimum:g}, got {value}")
        return number

    def integer(self, value: object, key: str, minimum: int | None = None) -> int:
        """An int (not a boolean), >= ``minimum`` if given."""
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"must be an integer, got {describe(value)}")
        if minimum is not None and value < minimum:
            raise self.fail(key, f"must be >= {minimum}, got {value}")
        return value

    def boolean(self, value: object, key: str) -> bool:
        if not isinstance(value, bool):
            raise self.fail(key, f"must be true or false, got {describe(value)}")
        return value

    def string(self, value: object, key: str, *, non_empty: bool = False) -> str:
        if not isinstance(value, str) or (non_empty and not value):
            what = "a non-empty string" if non_empty else "a string"
            raise self.fail(key, f"must be {what}, got {describe(value)}")
        return value
