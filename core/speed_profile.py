"""Speed profile along a path: the fastest v(s) within speed, acceleration, deceleration and
lateral-acceleration limits (paper Section IV: "the planner ... performs the correct speed
profile according to the maximum acceleration allowed").

On a grid s_0 < s_1 < ... < s_n (containing every curvature breakpoint) the speed at the nodes
is found by the classic two-pass method:

    cap_i      = min over the intervals next to node i of
                 min(v_max, v_segment, sqrt(a_lat / max|kappa| on the interval))
    forward:   v_{i+1}^2 = min(cap_{i+1}^2, v_i^2 + 2 a_max  (s_{i+1} - s_i))
    backward:  v_i^2     = min(v_i^2,      v_{i+1}^2 + 2 d_max (s_{i+1} - s_i))

Between nodes v^2 is linear in s, i.e. the acceleration a_i = (v_{i+1}^2 - v_i^2) / (2 ds) is
constant in time over interval i, which takes dt_i = 2 ds / (v_i + v_{i+1}). So the limits hold
everywhere, not only at the nodes: |a_i| is within [-d_max, a_max] by the two passes, and
v^2 |kappa| <= a_lat on each interval because v^2 and |kappa| are each bounded there by their
largest end value. The result is exact for this piecewise-constant-acceleration motion, so
s(t), v(t), a(t) can be read at any time (:meth:`SpeedProfile.at_time`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Relative slack on the boundary speeds (start/end) before they count as unreachable.
SPEED_TOLERANCE = 1e-9


@dataclass(frozen=True)
class SpeedProfile:
    """v(s) on a grid: arc length s [m], speed [m/s] and time t [s] at the nodes, and the
    constant acceleration accel [m/s^2] of each of the len(s) - 1 intervals."""

    s: np.ndarray
    speed: np.ndarray
    t: np.ndarray
    accel: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def at_time(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, v, a) at times ``t`` in [0, duration]: constant acceleration within intervals."""
        t = np.clip(np.asarray(t, dtype=np.float64), 0.0, self.duration)
        i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.accel) - 1)
        tau = t - self.t[i]
        accel = self.accel[i]
        speed = np.maximum(self.speed[i] + accel * tau, 0.0)
        s = np.minimum(self.s[i] + self.speed[i] * tau + 0.5 * accel * tau * tau, self.s[-1])
        return s, speed, accel


def speed_caps(
    interval_curvature: np.ndarray,
    interval_speed_limit: np.ndarray,
    max_lateral_accel: float,
) -> np.ndarray:
    """Per-node speed cap from per-interval limits.

    interval_curvature: max |kappa| on each interval [1/m]; interval_speed_limit: the speed
    limit of each interval [m/s] (global and per-segment). Returns len + 1 node caps.
    """
    with np.errstate(divide="ignore"):
        lateral = np.sqrt(max_lateral_accel / np.abs(interval_curvature))
    interval_cap = np.minimum(interval_speed_limit, lateral)
    caps = np.empty(len(interval_cap) + 1)
    caps[0] = interval_cap[0]
    caps[-1] = interval_cap[-1]
    caps[1:-1] = np.minimum(interval_cap[:-1], interval_cap[1:])
    return caps


def compute_speed_profile(
    s: np.ndarray,
    caps: np.ndarray,
    max_accel: float,
    max_decel: float,
    start_speed: float = 0.0,
    end_speed: float = 0.0,
) -> SpeedProfile:
    """The two-pass profile on grid ``s`` with node caps ``caps`` (see the module docstring).

    ValueError if the start or end speed exceeds its cap or cannot be kept (the path is too
    short to brake from start_speed, or to reach end_speed).
    """
    s = np.asarray(s, dtype=np.float64)
    caps = np.asarray(caps, dtype=np.float64)
    ds = np.diff(s)
    if len(s) < 2 or np.any(ds <= 0.0):
        raise ValueError("the profile grid must be increasing with at least two nodes")
    if start_speed < 0.0 or end_speed < 0.0:
        raise ValueError("start_speed and end_speed must be >= 0")
    tolerance = SPEED_TOLERANCE * max(1.0, float(np.max(caps)))
    if start_speed > caps[0] + tolerance:
        raise ValueError(f"start_speed {start_speed:g} m/s exceeds the limit {caps[0]:.3g} m/s "
                         "at the start of the path")
    if end_speed > caps[-1] + tolerance:
        raise ValueError(f"end_speed {end_speed:g} m/s exceeds the limit {caps[-1]:.3g} m/s "
                         "at the end of the path")
    v2 = caps.astype(np.float64) ** 2
    v2[0] = min(v2[0], start_speed**2)
    v2[-1] = min(v2[-1], end_speed**2)
    forward_gain = 2.0 * max_accel * ds
    backward_gain = 2.0 * max_decel * ds
    for i in range(len(ds)):  # forward pass: acceleration limit
        v2[i + 1] = min(v2[i + 1], v2[i] + forward_gain[i])
    for i in range(len(ds) - 1, -1, -1):  # backward pass: deceleration limit
        v2[i] = min(v2[i], v2[i + 1] + backward_gain[i])
    speed = np.sqrt(v2)
    if speed[0] < start_speed - tolerance:
        raise ValueError(f"cannot keep start_speed {start_speed:g} m/s: the path needs the car "
                         f"slower ({speed[0]:.3g} m/s) within the deceleration limit")
    if speed[-1] < end_speed - tolerance:
        raise ValueError(f"cannot reach end_speed {end_speed:g} m/s within the acceleration "
                         f"limit (at most {speed[-1]:.3g} m/s)")
    mean_speed = speed[:-1] + speed[1:]
    if np.any(mean_speed <= 0.0):
        raise ValueError("the speed profile stops inside the path (zero speed on an interval)")
    dt = 2.0 * ds / mean_speed
    t = np.concatenate([[0.0], np.cumsum(dt)])
    accel = (v2[1:] - v2[:-1]) / (2.0 * ds)
    if not math.isfinite(t[-1]):
        raise ValueError("the speed profile has an infinite duration")
    return SpeedProfile(s=s, speed=speed, t=t, accel=accel)
