"""The reference planner of the paper's Section IV: waypoints -> segments -> smooth path ->
speed profile -> sub-waypoints at Ts.

1. Waypoints (GPS-like points) define segments; corners are blended by clothoid - arc -
   clothoid curves, so the curvature kappa(s) is continuous (:mod:`core.path`).
2. A speed profile v(s) respects the speed limit (global and per segment), the acceleration
   and deceleration limits and the lateral-acceleration limit v^2 |kappa| <= a_lat
   (:mod:`core.speed_profile`).
3. The virtual car d moves along the path with that profile; each Ts it yields a sub-waypoint
   carrying the state of the paper's eq. 2 (standard axes) and its derivatives:

       x, y, theta   = path(s(t_k))          (theta = path tangent, unwrapped)
       v             = v(t_k),               v_dot     = a(t_k)     (profile)
       omega         = v kappa               (theta' = kappa s' = omega, eq. 2)
       omega_dot     = v_dot kappa + v^2 dkappa/ds

   These are exact derivatives of the sampled motion, so x' = v cos theta, y' = v sin theta,
   theta' = omega hold along it (kinematic consistency with the virtual car).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from core.path import CornerPath, build_corner_path
from core.reference import ReferenceTrajectory
from core.speed_profile import SpeedProfile, compute_speed_profile, speed_caps

#: Sample time of the sub-waypoints [s] (the paper's Ts).
DEFAULT_TS = 0.1
#: Default corner radius [m]: the paper's campus curves (radius >= 10 m).
DEFAULT_CORNER_RADIUS = 10.0
#: Default clothoid length at each side of a corner [m].
DEFAULT_TRANSITION_LENGTH = 5.0
#: Default spacing of the speed-profile grid [m].
DEFAULT_PROFILE_STEP = 0.1
#: Sample times are k Ts for k Ts <= duration (1 + this relative slack).
_TIME_SLACK = 1e-9


@dataclass(frozen=True)
class SpeedLimits:
    """Limits of the reference motion (SI): speed [m/s], acceleration and deceleration
    [m/s^2, both > 0], lateral acceleration v^2 |kappa| [m/s^2]. Defaults suit the paper's
    walking-to-cycling speeds."""

    max_speed: float = 3.0
    max_accel: float = 1.0
    max_decel: float = 1.5
    max_lateral_accel: float = 1.5

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_accel", "max_decel", "max_lateral_accel"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"{name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
            object.__setattr__(self, name, float(value))


#: Largest profile grid / reference sample count a plan may have (a typo such as a 1e12 m
#: corner radius must be an error, not an attempt to allocate terabytes): 2e6 samples are
#: 55 h at Ts = 0.1 s, 16 MB per signal.
MAX_PLAN_POINTS = 2_000_000


def plan_path(
    waypoints: Sequence[tuple[float, float]],
    closed: bool = False,
    corner_radius: float | Sequence[float] = DEFAULT_CORNER_RADIUS,
    transition_length: float | Sequence[float] = DEFAULT_TRANSITION_LENGTH,
) -> CornerPath:
    """Step 1: the curvature-continuous path through the waypoints."""
    return build_corner_path(waypoints, corner_radius, transition_length, closed)


def plan_speed_profile(
    path: CornerPath,
    limits: SpeedLimits,
    laps: int = 1,
    start_speed: float = 0.0,
    end_speed: float = 0.0,
    segment_max_speed: Sequence[float] | None = None,
    profile_step: float = DEFAULT_PROFILE_STEP,
) -> SpeedProfile:
    """Step 2: the speed profile over ``laps`` traversals of ``path``."""
    if not (math.isfinite(profile_step) and profile_step > 0.0):
        raise ValueError(f"profile_step must be finite and > 0, got {profile_step!r}")
    breakpoints = path.breakpoints()
    points = laps * (path.length / profile_step + len(breakpoints))
    if not points <= MAX_PLAN_POINTS:
        raise ValueError(f"the path ({laps} x {path.length:.6g} m) needs {points:.3g} profile "
                         f"points at {profile_step:g} m, more than the limit {MAX_PLAN_POINTS:,}")
    grid = [np.array([0.0])]
    for lap in range(laps):
        offset = lap * path.length
        for start, end in itertools.pairwise(breakpoints):
            n = max(1, math.ceil((end - start) / profile_step))
            grid.append(offset + np.linspace(start, end, n + 1)[1:])
    s = np.concatenate(grid)
    ds = np.diff(s)
    # curvature is linear on each interval (the grid holds every breakpoint): read its slope
    # and segment at the midpoint, its end values from the interval's own piece
    middle = path.evaluate(s[:-1] + 0.5 * ds)
    left = middle.curvature - 0.5 * ds * middle.curvature_rate
    right = middle.curvature + 0.5 * ds * middle.curvature_rate
    interval_curvature = np.maximum(np.abs(left), np.abs(right))
    interval_limit = np.full(len(ds), limits.max_speed)
    if segment_max_speed is not None:
        caps = np.asarray(segment_max_speed, dtype=np.float64)
        segments = int(max(p.segment for p in path.pieces)) + 1
        if caps.shape != (segments,):
            raise ValueError(f"segment_max_speed needs one value per segment ({segments}), "
                             f"got {caps.size}")
        if not np.all(np.isfinite(caps) & (caps > 0.0)):
            raise ValueError("segment_max_speed values must be finite and > 0")
        interval_limit = np.minimum(interval_limit, caps[middle.segment])
    node_caps = speed_caps(interval_curvature, interval_limit, limits.max_lateral_accel)
    return compute_speed_profile(s, node_caps, limits.max_accel, limits.max_decel,
                                 start_speed, end_speed)


#: Most samples one reference may have (8 columns of float64 each, and a signal log of 31):
#: 2e6 samples are 55 h at Ts = 0.1 s and about 0.6 GB of memory in all.
MAX_SAMPLES = 2_000_000


def sample_reference(path: CornerPath, profile: SpeedProfile, ts: float) -> ReferenceTrajectory:
    """Step 3: sub-waypoints every ``ts`` seconds while the virtual car runs the profile."""
    exact = profile.duration / ts * (1.0 + _TIME_SLACK) + 1
    if not exact <= MAX_SAMPLES:
        raise ValueError(f"ts = {ts:g} s gives {exact:.3g} samples over the {profile.duration:.4g} "
                         f"s reference (at most {MAX_SAMPLES:,}); use a larger ts")
    count = math.floor(exact - 1) + 1
    t = np.arange(count) * ts
    s, speed, accel = profile.at_time(t)
    state = path.evaluate(s)
    yaw_rate = speed * state.curvature
    yaw_accel = accel * state.curvature + speed * speed * state.curvature_rate
    return ReferenceTrajectory(
        t=t, x=state.x, y=state.y, yaw=state.yaw, speed=speed, yaw_rate=yaw_rate,
        accel=accel, yaw_accel=yaw_accel, ts=ts,
    )


def plan_reference(
    waypoints: Sequence[tuple[float, float]],
    limits: SpeedLimits | None = None,
    ts: float = DEFAULT_TS,
    closed: bool = False,
    start_speed: float = 0.0,
    end_speed: float = 0.0,
    *,
    laps: int = 1,
    corner_radius: float | Sequence[float] = DEFAULT_CORNER_RADIUS,
    transition_length: float | Sequence[float] = DEFAULT_TRANSITION_LENGTH,
    segment_max_speed: Sequence[float] | None = None,
    profile_step: float = DEFAULT_PROFILE_STEP,
) -> ReferenceTrajectory:
    """Waypoints [(x, y) m] -> sub-waypoints at ``ts`` [s] (the three steps above).

    closed: the waypoints form a circuit (driven ``laps`` times, starting where the corner at
    waypoint 0 ends); start_speed / end_speed [m/s]: 0 = from / to rest. corner_radius [m] and
    transition_length [m] shape the corner blends (one value, or one per waypoint);
    segment_max_speed [m/s]: optional speed limit per segment (segment i runs from waypoint i
    to i + 1; a corner's first half belongs to its incoming segment). ValueError on bad input.
    """
    limits = SpeedLimits() if limits is None else limits
    if not (isinstance(ts, int | float) and math.isfinite(ts) and ts > 0.0):
        raise ValueError(f"ts must be a finite number > 0, got {ts!r}")
    if isinstance(laps, bool) or not isinstance(laps, int) or laps < 1:
        raise ValueError(f"laps must be an integer >= 1, got {laps!r}")
    if laps > 1 and not closed:
        raise ValueError("laps > 1 needs a closed path")
    for name, value in (("start_speed", start_speed), ("end_speed", end_speed)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if value > limits.max_speed:
            raise ValueError(f"{name} {value:g} m/s exceeds max_speed {limits.max_speed:g} m/s")
    path = plan_path(waypoints, closed, corner_radius, transition_length)
    profile = plan_speed_profile(path, limits, laps, start_speed, end_speed, segment_max_speed,
                                 profile_step)
    return sample_reference(path, profile, float(ts))
