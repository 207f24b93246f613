"""The controller protocol the bench calls, and construction of a law by name.

    controller = make_controller("smc", gains={"P2": 2.0}, options={"switching": "tanh"})
    command = controller.step(measurement, reference, dt)      # once per sample
    controller.internals    # xe, ye, theta_e, s1, s2, omega_cmd, v_cmd, status (floats)

status holds the int bit field of controllers.status.ControllerStatus as a float.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Protocol, runtime_checkable

from controllers.lyapunov import LyapunovController, LyapunovGains, LyapunovOptions
from controllers.sliding_mode import SlidingModeController, SlidingModeGains, SlidingModeOptions
from controllers.types import Command, ReferenceSample, VehiclePose

#: Keys every controller's `internals` holds, in the order the diagnostics log them.
INTERNAL_KEYS = ("xe", "ye", "theta_e", "s1", "s2", "omega_cmd", "v_cmd", "status")


@runtime_checkable
class Controller(Protocol):
    """One path-following law with explicit state."""

    law: str

    def reset(self) -> None:
        """Return to the freshly constructed state."""
        ...

    def step(self, measurement: VehiclePose, reference: ReferenceSample, dt: float) -> Command:
        """Compute the command for one sample of length dt [s]."""
        ...

    @property
    def internals(self) -> dict[str, float]:
        """Values of the last step (INTERNAL_KEYS), all finite floats."""
        ...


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
