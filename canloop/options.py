"""Parsing of repeated ``NAME=VALUE`` command-line options (gains, controller options, plant
parameters) into typed values, with one-line errors; the options and defaults the bench
commands share with ``canloop.bench`` (authentication, the controller's start-up wait)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from core.errors import CanloopError

STARTUP_TIMEOUT = 60.0
"""s: how long `canloop run` waits for the controller process it spawns to say ready
(``BenchOptions.startup_timeout``, ``--startup-timeout``)."""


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


# --- SecOC authentication (--auth / --key-file) ---------------------------------------------


def add_auth_arguments(parser, default_help: str) -> None:
    """``--auth on|off`` and ``--key-file`` (the key: 32 hex digits; else $CANLOOP_SECOC_KEY)."""
    parser.add_argument("--auth", choices=("on", "off"),
                        help=f"SecOC authentication of commands and BenchControl ({default_help})")
    parser.add_argument("--key-file", type=Path, metavar="PATH",
                        help="SecOC key file, 32 hex digits (default: $CANLOOP_SECOC_KEY)")


def resolve_auth(auth: str | None, key_file: Path | None, default_on: bool):
    """The SecOC key if authentication is on (``auth``, else ``default_on``), else None.

    A missing or bad key is a one-line CanloopError naming its source, never the key.
    """
    from can_bridge.codec import SecOCKeyError, load_key

    on = default_on if auth is None else auth == "on"
    if not on:
        if key_file is not None and auth == "off":
            raise CanloopError("--key-file given with --auth off")
        return None
    try:
        return load_key(key_file)
    except SecOCKeyError as error:
        raise CanloopError(f"--auth on: {error}") from None
