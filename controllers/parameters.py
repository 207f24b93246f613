"""Gains and options dataclass fields with their unit and help text (``canloop laws`` shows
them): ``field(default, metadata={"unit": ..., "help": ..., "choices": ...})``."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any


def param(default: Any, unit: str = "", help: str = "", choices: Sequence[str] = ()) -> Any:
    """A dataclass field with ``unit``, ``help`` and ``choices`` metadata."""
    metadata = {"unit": unit, "help": help, "choices": tuple(choices)}
    return dataclasses.field(default=default, metadata=metadata)


def describe(cls: type) -> list[dict[str, Any]]:
    """name, default, unit, help, choices of every field of the dataclass ``cls``."""
    rows = []
    for item in dataclasses.fields(cls):
        default = item.default if item.default is not dataclasses.MISSING else None
        meta = item.metadata or {}
        rows.append({"name": item.name, "default": default, "unit": meta.get("unit", ""),
                     "help": meta.get("help", ""), "choices": tuple(meta.get("choices", ()))})
    return rows
