"""The controller protocol the bench calls (the loop, the CAN controller node, replay).

    command = controller.step(measurement, reference, dt)      # once per sample
    controller.internals    # xe, ye, theta_e, s1, s2, omega_cmd, v_cmd, status (floats)

status holds the int bit field of core.status.ControllerStatus as a float.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from core.types import Command, ReferenceSample, VehiclePose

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
