"""Kinematic consistency of an imported reference, and re-deriving it from x, y.

A reference sample carries x, y, yaw theta, speed v, yaw rate omega (and v', omega'). For the
virtual car to be a car these must agree with each other (standard axes):

    theta ~ atan2(y', x')  (the chord direction),   v ~ hypot(x', y')  (the chord speed),
    omega ~ theta'

with the derivatives taken by central differences (numpy.gradient) at Ts. The check reports
max and RMS of each mismatch over the inner samples (the two ends only have one-sided, first
order differences), the heading only where the chord speed is above MOVING_SPEED.

Re-derivation (scenario option ``[reference] derive = "xy"``): x and y are smoothed by a
Gaussian kernel of standard deviation ``smoothing`` seconds (odd reflection at the ends, so a
straight start stays straight), then v = hypot(x', y'), theta = unwrap(atan2(y', x')) (held
from the nearest moving sample where v < MOVING_SPEED), omega = theta', v' and omega' by central
differences again; x, y themselves are kept as in the file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.reference import ReferenceTrajectory

#: Below this chord speed [m/s] the chord direction is not a heading.
MOVING_SPEED = 0.2
#: Mismatches above these are reported as inconsistent: heading [rad], speed [m/s], yaw rate
#: [rad/s] (max over the file).
TOLERANCES = (math.radians(2.0), 0.1, 0.05)


@dataclass(frozen=True)
class ConsistencyReport:
    """Max / RMS mismatch of theta vs chord direction [rad], v vs chord speed [m/s], omega vs
    theta' [rad/s]."""

    samples: int
    heading_max: float
    heading_rms: float
    speed_max: float
    speed_rms: float
    yaw_rate_max: float
    yaw_rate_rms: float

    @property
    def consistent(self) -> bool:
        heading, speed, yaw_rate = TOLERANCES
        return (self.heading_max <= heading and self.speed_max <= speed
                and self.yaw_rate_max <= yaw_rate)  # fmt: skip

    def summary(self) -> str:
        """One line: the three mismatches (max / RMS)."""
        verdict = "consistent" if self.consistent else "NOT kinematically consistent"
        return (f"reference {verdict}: heading vs chord direction max "
                f"{math.degrees(self.heading_max):.2f} deg (RMS "
                f"{math.degrees(self.heading_rms):.2f}), speed vs chord speed max "
                f"{self.speed_max:.3f} m/s (RMS {self.speed_rms:.3f}), yaw rate vs heading "
                f"rate max {self.yaw_rate_max:.3f} rad/s "
                f"(RMS {self.yaw_rate_rms:.3f})")  # fmt: skip


def _max_rms(values: np.ndarray) -> tuple[float, float]:
    if values.size == 0:
        return 0.0, 0.0
    return float(np.max(np.abs(values))), float(np.sqrt(np.mean(values * values)))


def _gradient(values: np.ndarray, ts: float) -> np.ndarray:
    return np.gradient(values, ts) if len(values) > 1 else np.zeros_like(values)


def check_consistency(reference: ReferenceTrajectory) -> ConsistencyReport:
    """The three mismatches of the module docstring."""
    ts = reference.ts
    vx, vy = _gradient(reference.x, ts), _gradient(reference.y, ts)
    chord_speed = np.hypot(vx, vy)
    moving = chord_speed > MOVING_SPEED
    chord_heading = np.arctan2(vy, vx)
    heading = np.angle(np.exp(1j * (reference.yaw - chord_heading)))
    speed = reference.speed - chord_speed
    yaw_rate = reference.yaw_rate - _gradient(reference.yaw, ts)
    if len(reference) > 2:  # the one-sided end differences are first order only: left out
        inner = slice(1, -1)
        heading, speed, yaw_rate, moving = (heading[inner], speed[inner], yaw_rate[inner],
                                            moving[inner])  # fmt: skip
    heading = heading[moving]
    return ConsistencyReport(len(reference), *_max_rms(heading), *_max_rms(speed),
                             *_max_rms(yaw_rate))  # fmt: skip


def gaussian_smooth(values: np.ndarray, sigma_samples: float) -> np.ndarray:
    """Gaussian filter (std sigma_samples) with odd reflection at both ends."""
    if sigma_samples <= 0.0 or len(values) < 3:
        return values.copy()
    half = max(1, min(math.ceil(4.0 * sigma_samples), len(values) - 1))
    k = np.arange(-half, half + 1)
    kernel = np.exp(-0.5 * (k / sigma_samples) ** 2)
    kernel /= kernel.sum()
    head = 2.0 * values[0] - values[half:0:-1]
    tail = 2.0 * values[-1] - values[-2:-half - 2:-1]
    padded = np.concatenate([head, values, tail])
    return np.convolve(padded, kernel, mode="valid")


def _hold_where_still(heading: np.ndarray, moving: np.ndarray) -> np.ndarray:
    """Replace the heading of still samples by the nearest moving sample's."""
    if not moving.any():
        return np.zeros_like(heading)
    index = np.arange(len(heading))
    moving_index = index[moving]
    nearest = np.searchsorted(moving_index, index).clip(0, len(moving_index) - 1)
    before = (nearest - 1).clip(0)
    use_before = np.abs(moving_index[before] - index) < np.abs(moving_index[nearest] - index)
    chosen = np.where(use_before, moving_index[before], moving_index[nearest])
    return heading[chosen]


def rederive_from_xy(reference: ReferenceTrajectory, smoothing: float) -> ReferenceTrajectory:
    """v, theta, omega, v', omega' from the smoothed x, y (module docstring)."""
    if not (math.isfinite(smoothing) and smoothing >= 0.0):
        raise ValueError(f"smoothing must be >= 0 s, got {smoothing!r}")
    ts = reference.ts
    sigma = smoothing / ts
    x = gaussian_smooth(np.asarray(reference.x), sigma)
    y = gaussian_smooth(np.asarray(reference.y), sigma)
    vx, vy = _gradient(x, ts), _gradient(y, ts)
    speed = np.hypot(vx, vy)
    moving = speed > MOVING_SPEED
    heading = _hold_where_still(np.arctan2(vy, vx), moving)
    heading = np.unwrap(heading)
    # keep the file's first heading branch (a multiple of 2 pi) so yaw stays comparable
    heading += 2.0 * math.pi * round((reference.yaw[0] - heading[0]) / (2.0 * math.pi))
    yaw_rate = _gradient(heading, ts)
    return ReferenceTrajectory(
        t=reference.t, x=reference.x, y=reference.y, yaw=heading, speed=speed,
        yaw_rate=yaw_rate, accel=_gradient(speed, ts), yaw_accel=_gradient(yaw_rate, ts), ts=ts,
    )  # fmt: skip
