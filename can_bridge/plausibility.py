"""Plant-side plausibility of received commands (in the spirit of openpilot's panda safety
model: the actuator side decides what it accepts, whatever the controller asks).

A command that passed the codec's E2E checks is still checked against the scenario's
``[plausibility]`` limits before the plant applies it, relative to the command applied last:

- ``mode_off``: ControlMode OFF -- the controller does not claim control; nothing is applied
  (the plant holds, and goes to its safe stop like for a silent controller);
- ``steering_range`` / ``speed_range``: |set-point| above ``max_steering`` / ``max_speed``;
- ``steering_step``: |steering - last| > ``max_steering_rate`` * Ts;
- ``speed_step``: an *increase* of |speed| by more than ``max_speed_rate`` * Ts (braking,
  the safe direction, is never limited; a sign change counts as an increase from 0).

With ``action = "reject"`` the command is not applied (counted as missed by the gateway);
with ``"limit"`` it is clamped to the limits and applied. Every case is counted by reason.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from enum import StrEnum

from can_bridge.codec import CommandSample, ControlMode
from core.scenario.model import PlausibilityLimits
from core.types import Command

#: Slack on every limit: one DBC resolution step of the signal (0.0001 rad, 0.001 m/s).
STEERING_SLACK = 1e-4
SPEED_SLACK = 1e-3


class PlausibilityReason(StrEnum):
    """Why the plant did not apply a command as received (own reasons; the codec's
    ``RejectReason`` covers the frame checks before this)."""

    MODE_OFF = "mode_off"
    STEERING_RANGE = "steering_range"
    STEERING_STEP = "steering_step"
    SPEED_RANGE = "speed_range"
    SPEED_STEP = "speed_step"


@dataclass(frozen=True)
class ResolvedLimits:
    """Plausibility limits with every value known (the bench fills in the derived ones)."""

    max_steering: float
    max_steering_rate: float
    max_speed: float
    max_speed_rate: float
    action: str = "reject"

    @classmethod
    def resolve(
        cls, limits: PlausibilityLimits, *, steering_max: float, speed_max: float
    ) -> ResolvedLimits:
        """Derived defaults: the plant's steering limit and the scenario's speed limit, with
        a margin (0.01 rad; 25 % + 1 m/s: the laws' speed term overshoots the reference)."""
        return cls(
            max_steering=limits.max_steering if limits.max_steering is not None
            else steering_max + 0.01,
            max_steering_rate=limits.max_steering_rate,
            max_speed=limits.max_speed if limits.max_speed is not None
            else 1.25 * speed_max + 1.0,
            max_speed_rate=limits.max_speed_rate,
            action=limits.action,
        )  # fmt: skip

    def as_dict(self) -> dict[str, float | str]:
        return {"max_steering": self.max_steering, "max_steering_rate": self.max_steering_rate,
                "max_speed": self.max_speed, "max_speed_rate": self.max_speed_rate,
                "action": self.action}  # fmt: skip


class PlausibilityCheck:
    """Checks each command against ``limits`` and the last applied command; counts reasons."""

    def __init__(self, limits: ResolvedLimits, ts: float) -> None:
        if ts <= 0 or not math.isfinite(ts):
            raise ValueError(f"ts must be a positive finite number, got {ts!r}")
        self.limits = limits
        self.ts = ts
        self.counts: Counter[PlausibilityReason] = Counter()

    def check(
        self, sample: CommandSample, last: Command
    ) -> tuple[Command | None, list[PlausibilityReason]]:
        """(command to apply or None, the reasons found); reasons are counted."""
        if sample.mode is ControlMode.OFF:
            self.counts[PlausibilityReason.MODE_OFF] += 1
            return None, [PlausibilityReason.MODE_OFF]
        lim = self.limits
        steering, speed = sample.command.steering_angle, sample.command.speed
        reasons: list[PlausibilityReason] = []
        if abs(steering) > lim.max_steering + STEERING_SLACK:
            reasons.append(PlausibilityReason.STEERING_RANGE)
            steering = math.copysign(lim.max_steering, steering)
        step = lim.max_steering_rate * self.ts
        if abs(steering - last.steering_angle) > step + STEERING_SLACK:
            reasons.append(PlausibilityReason.STEERING_STEP)
            steering = last.steering_angle + math.copysign(step, steering - last.steering_angle)
        if abs(speed) > lim.max_speed + SPEED_SLACK:
            reasons.append(PlausibilityReason.SPEED_RANGE)
            speed = math.copysign(lim.max_speed, speed)
        base = abs(last.speed) if speed * last.speed > 0 else 0.0
        rise = lim.max_speed_rate * self.ts
        if abs(speed) - base > rise + SPEED_SLACK:
            reasons.append(PlausibilityReason.SPEED_STEP)
            speed = math.copysign(base + rise, speed)
        for reason in reasons:
            self.counts[reason] += 1
        if not reasons:
            return sample.command, reasons
        if lim.action == "limit":
            return Command(steering, speed), reasons
        return None, reasons

    def as_dict(self) -> dict[str, int]:
        """Every reason (zeros included), keyed by its string value."""
        return {reason.value: self.counts[reason] for reason in PlausibilityReason}
