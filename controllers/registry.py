"""Construction of a control law by name (the protocol it implements: core.controller).

    controller = make_controller("smc", gains={"P2": 2.0}, options={"switching": "tanh"})
    command = controller.step(measurement, reference, dt)      # once per sample
    controller.internals    # xe, ye, theta_e, s1, s2, omega_cmd, v_cmd, status (floats)

status holds the int bit field of core.status.ControllerStatus as a float.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from controllers.lyapunov import LyapunovController, LyapunovGains, LyapunovOptions
from controllers.sliding_mode import SlidingModeController, SlidingModeGains, SlidingModeOptions
from core.controller import INTERNAL_KEYS, Controller

LAWS: dict[str, type] = {"lyapunov": LyapunovController, "smc": SlidingModeController}

_PARAMETER_TYPES: dict[str, tuple[type, type]] = {
    "lyapunov": (LyapunovGains, LyapunovOptions),
    "smc": (SlidingModeGains, SlidingModeOptions),
}


def _check_law(law: str) -> tuple[type, type]:
    if law not in LAWS:
        raise ValueError(f"unknown control law {law!r}; choose one of {', '.join(LAWS)}")
    return _PARAMETER_TYPES[law]


def _build(kind: str, law: str, cls: type, values: Mapping[str, object] | None) -> object:
    names = [field.name for field in dataclasses.fields(cls)]
    for name in values or {}:
        if name not in names:
            raise ValueError(f"unknown {kind} {name!r} for law {law!r}; valid: {', '.join(names)}")
    return cls(**dict(values or {}))


def default_gains(law: str) -> dict[str, float]:
    """The paper's gains of a law (Lyapunov: Section IV.A, SMC: Table I)."""
    gains_type, _ = _check_law(law)
    return dataclasses.asdict(gains_type())


def default_options(law: str) -> dict[str, object]:
    """The default options of a law (see LyapunovOptions / SlidingModeOptions)."""
    _, options_type = _check_law(law)
    return dataclasses.asdict(options_type())


def make_controller(
    law: str,
    wheelbase: float = 1.794,
    gains: Mapping[str, float] | None = None,
    options: Mapping[str, object] | None = None,
) -> Controller:
    """Build a controller by law name; unknown or invalid gains/options -> ValueError."""
    gains_type, options_type = _check_law(law)
    return LAWS[law](
        wheelbase,
        _build("gain", law, gains_type, gains),
        _build("option", law, options_type, options),
    )


__all__ = [
    "INTERNAL_KEYS",
    "LAWS",
    "Controller",
    "default_gains",
    "default_options",
    "make_controller",
]
