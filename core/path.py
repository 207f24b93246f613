"""Curvature-continuous path through waypoints: straight segments blended at each corner by a
symmetric clothoid - circular arc - clothoid curve (the road-design "spiral transition").

Geometry (paper Section IV: "the space between two way points is called segment"):
the polyline through the waypoints is kept on the straights; at each interior waypoint (every
waypoint when the path is closed) with deflection angle Delta (signed, left positive) the
corner is replaced by

    clothoid  kappa: 0 -> kappa_m over L_s       (turns Delta_s = kappa_m L_s / 2)
    arc       kappa = kappa_m over L_a           (turns Delta - 2 Delta_s)
    clothoid  kappa: kappa_m -> 0 over L_s

with kappa_m = sign(Delta) / R (R = ``corner_radius``, L_s = ``transition_length``). If the
corner is too gentle for two full transitions (|Delta| < L_s / R), there is no arc and the peak
curvature drops to kappa_m = Delta / L_s, i.e. a larger radius. The curvature is thus
continuous and piecewise linear in arc length s; heading theta(s) = theta_0 + int kappa ds is
continuous and piecewise quadratic. By symmetry the blend starts and ends at the tangent
distance T = Y_e / sin(Delta) from the waypoint along both segments, where (X_e, Y_e) is the
blend's end point in the frame of its start.

Positions: lines and arcs in closed form; clothoids by Gauss-Legendre quadrature of
(cos theta, sin theta), exact to rounding since each clothoid turns by at most |Delta| / 2.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: Corners turning less than this [rad] are treated as straight (no blend).
STRAIGHT_DEFLECTION = 1e-9
#: The sharpest corner that can be blended [rad]: T grows like tan(Delta / 2).
MAX_DEFLECTION = math.radians(170.0)
#: Two consecutive waypoints closer than this [m] are rejected (undefined heading).
MIN_SEGMENT_LENGTH = 1e-6
#: Gauss-Legendre nodes for the clothoid integrals (exact to ~1e-15 for turns <= 90 deg).
QUADRATURE_NODES = 24
#: Slack [m] allowed when checking that the blends fit into their segments.
FIT_TOLERANCE = 1e-9

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(QUADRATURE_NODES)


@dataclass(frozen=True, slots=True)
class PathPiece:
    """One piece with linear curvature: kappa(u) = curvature + curvature_rate * u, 0 <= u <= L.

    start_s [m] is the arc length at the piece's start; x, y [m], yaw [rad] its start pose;
    segment is the index of the waypoint segment the piece belongs to (for per-segment limits).
    """

    start_s: float
    length: float
    x: float
    y: float
    yaw: float
    curvature: float
    curvature_rate: float
    segment: int

    def end_pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) at the piece's end."""
        x, y, yaw = _piece_pose(self, np.array([self.length]))
        return float(x[0]), float(y[0]), float(yaw[0])


@dataclass(frozen=True)
class PathState:
    """The path evaluated at arc lengths s: pose, curvature kappa [1/m], dkappa/ds [1/m^2]."""

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    curvature: np.ndarray
    curvature_rate: np.ndarray
    segment: np.ndarray


@dataclass(frozen=True)
class CornerPath:
    """A chain of :class:`PathPiece` from ``start_s = 0`` to ``length``.

    For a closed path the chain is one lap; :meth:`evaluate` is then periodic in s (yaw grows by
    ``lap_turn`` per lap, so it stays continuous over several laps).
    """

    pieces: tuple[PathPiece, ...]
    closed: bool

    @property
    def length(self) -> float:
        last = self.pieces[-1]
        return last.start_s + last.length

    @property
    def lap_turn(self) -> float:
        """Heading gained over one traversal [rad]; exactly 2 pi k for a closed loop."""
        last = self.pieces[-1]
        turn = float(_piece_pose(last, np.array([last.length]))[2][0] - self.pieces[0].yaw)
        if self.closed:
            turn = 2.0 * math.pi * round(turn / (2.0 * math.pi))
        return turn

    def breakpoints(self) -> np.ndarray:
        """Arc lengths where the curvature's slope changes (piece joints), 0 and length included."""
        return np.array([p.start_s for p in self.pieces] + [self.length])

    def evaluate(self, s: np.ndarray | float) -> PathState:
        """Pose, curvature and curvature slope at arc lengths ``s`` [m].

        Open paths need 0 <= s <= length; closed paths accept any s >= 0 (laps).
        """
        s = np.atleast_1d(np.asarray(s, dtype=np.float64))
        length = self.length
        lap = np.zeros_like(s)
        if self.closed:
            lap = np.floor(s / length)
            # The end of a lap is evaluated on that lap (keeps s = length on the last piece).
            lap = np.where((s - lap * length <= 0.0) & (lap > 0.0), lap - 1.0, lap)
            local = s - lap * length
        else:
            local = s
        if np.any(local < -FIT_TOLERANCE) or np.any(local > length + FIT_TOLERANCE):
            raise ValueError(f"arc length outside the path [0, {length:g}] m")
        starts = np.array([p.start_s for p in self.pieces])
        index = np.clip(np.searchsorted(starts, local, side="right") - 1, 0, len(self.pieces) - 1)
        x = np.empty_like(s)
        y = np.empty_like(s)
        yaw = np.empty_like(s)
        curvature = np.empty_like(s)
        curvature_rate = np.empty_like(s)
        segment = np.empty(s.shape, dtype=np.int64)
        for i in np.unique(index):
            piece = self.pieces[i]
            mask = index == i
            u = np.clip(local[mask] - piece.start_s, 0.0, piece.length)
            x[mask], y[mask], yaw[mask] = _piece_pose(piece, u)
            curvature[mask] = piece.curvature + piece.curvature_rate * u
            curvature_rate[mask] = piece.curvature_rate
            segment[mask] = piece.segment
        yaw = yaw + lap * self.lap_turn
        return PathState(x, y, yaw, curvature, curvature_rate, segment)


def _piece_pose(piece: PathPiece, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose after arc length u along the piece: theta(u) = yaw + k u + k' u^2 / 2."""
    k, dk = piece.curvature, piece.curvature_rate
    yaw = piece.yaw + k * u + 0.5 * dk * u * u
    if dk == 0.0 and abs(k) < 1e-12:  # straight line
        return piece.x + u * math.cos(piece.yaw), piece.y + u * math.sin(piece.yaw), yaw
    if dk == 0.0:  # circular arc, closed form
        x = piece.x + (np.sin(yaw) - math.sin(piece.yaw)) / k
        y = piece.y - (np.cos(yaw) - math.cos(piece.yaw)) / k
        return x, y, yaw
    # clothoid: x = x0 + int_0^u cos(theta(w)) dw, by Gauss-Legendre on [0, u]
    half = 0.5 * u[:, None]
    w = half * (_GL_NODES[None, :] + 1.0)
    theta = piece.yaw + k * w + 0.5 * dk * w * w
    x = piece.x + np.sum(half * _GL_WEIGHTS * np.cos(theta), axis=1)
    y = piece.y + np.sum(half * _GL_WEIGHTS * np.sin(theta), axis=1)
    return x, y, yaw


def corner_blend(
    deflection: float, corner_radius: float, transition_length: float
) -> tuple[list[tuple[float, float, float]], float]:
    """The blend of one corner in its own frame.

    Returns the pieces as (length, curvature at start, curvature_rate) and the tangent length
    T [m] from the waypoint to the blend's start (and end).
    """
    magnitude = abs(deflection)
    if magnitude < STRAIGHT_DEFLECTION:
        return [], 0.0
    sign = math.copysign(1.0, deflection)
    if transition_length > 0.0 and magnitude < transition_length / corner_radius:
        peak = sign * magnitude / transition_length  # gentle corner: two clothoids, no arc
        arc_length = 0.0
    else:
        peak = sign / corner_radius
        arc_length = (magnitude - transition_length / corner_radius) * corner_radius
    spec: list[tuple[float, float, float]] = []
    if transition_length > 0.0:
        spec.append((transition_length, 0.0, peak / transition_length))
    if arc_length > 0.0:
        spec.append((arc_length, peak, 0.0))
    if transition_length > 0.0:
        spec.append((transition_length, peak, -peak / transition_length))
    x = y = yaw = 0.0
    for length, curvature, rate in spec:
        x, y, yaw = PathPiece(0.0, length, x, y, yaw, curvature, rate, 0).end_pose()
    tangent = y / math.sin(deflection)
    return spec, tangent


def build_corner_path(
    waypoints: Sequence[tuple[float, float]],
    corner_radius: float | Sequence[float],
    transition_length: float | Sequence[float] = 0.0,
    closed: bool = False,
) -> CornerPath:
    """Straight segments through ``waypoints`` with clothoid-arc-clothoid blends at corners.

    ``corner_radius`` R [m] (> 0) and ``transition_length`` L_s [m] (>= 0; 0 gives plain arcs,
    curvature then jumps) apply to every corner, or give one value per waypoint (the ends of an
    open path are ignored). A closed path starts where the blend at waypoint 0 ends (at
    waypoint 0 itself when its neighbours are collinear) and ends there after one lap.
    ValueError when a blend does not fit its segments.
    """
    points = np.array(waypoints, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError("waypoints must be a sequence of (x, y) pairs")
    if not np.all(np.isfinite(points)):
        raise ValueError("waypoints must be finite")
    given = len(points)
    if closed and given > 2 and np.allclose(points[0], points[-1], atol=MIN_SEGMENT_LENGTH):
        points = points[:-1]  # the closing point repeated: drop it (and its per-point values)
    count = len(points)
    if count < (3 if closed else 2):
        raise ValueError(f"a {'closed' if closed else 'open'} path needs at least "
                         f"{3 if closed else 2} distinct waypoints, got {count}")
    radii = _per_waypoint("corner_radius", corner_radius, given)[:count]
    transitions = _per_waypoint("transition_length", transition_length, given)[:count]
    if np.any(radii <= 0.0):
        raise ValueError("corner_radius must be > 0")
    if np.any(transitions < 0.0):
        raise ValueError("transition_length must be >= 0")

    segment_count = count if closed else count - 1
    starts = points[:segment_count]
    ends = points[(np.arange(segment_count) + 1) % count]
    vectors = ends - starts
    lengths = np.hypot(vectors[:, 0], vectors[:, 1])
    short = np.flatnonzero(lengths < MIN_SEGMENT_LENGTH)
    if short.size:
        i = int(short[0])
        raise ValueError(f"waypoints {i} and {(i + 1) % count} coincide")
    headings = np.arctan2(vectors[:, 1], vectors[:, 0])

    # corner i sits at waypoint i, between segment i-1 (incoming) and segment i (outgoing)
    corners: dict[int, tuple[list[tuple[float, float, float]], float]] = {}
    for i in range(count) if closed else range(1, count - 1):
        deflection = _wrap(headings[i] - headings[i - 1])
        if abs(deflection) > MAX_DEFLECTION:
            raise ValueError(f"waypoint {i}: turn of {math.degrees(deflection):.1f} deg is "
                             f"sharper than {math.degrees(MAX_DEFLECTION):.0f} deg")
        corners[i] = corner_blend(deflection, radii[i], transitions[i])

    def tangent(i: int) -> float:
        return corners[i][1] if i in corners else 0.0

    for j in range(segment_count):
        end_corner = (j + 1) % count
        needed = tangent(j) + tangent(end_corner)
        if needed > lengths[j] + FIT_TOLERANCE:
            raise ValueError(
                f"segment from waypoint {j} to {end_corner} is {lengths[j]:.2f} m long, but its "
                f"corner blends need {needed:.2f} m: lower corner_radius or transition_length"
            )

    pieces: list[PathPiece] = []
    s = 0.0
    # start: exit of corner 0 (closed) or waypoint 0 (open), heading of segment 0
    heading = headings[0]
    x, y = points[0] + tangent(0) * np.array([math.cos(heading), math.sin(heading)])
    yaw = heading
    for j in range(segment_count):
        end_corner = (j + 1) % count
        straight = lengths[j] - tangent(j) - tangent(end_corner)
        if straight > FIT_TOLERANCE:
            pieces.append(PathPiece(s, straight, x, y, yaw, 0.0, 0.0, j))
            s += straight
            x, y, yaw = pieces[-1].end_pose()
        if end_corner not in corners or not corners[end_corner][0]:
            continue
        spec = corners[end_corner][0]
        half = 0.5 * sum(length for length, _, _ in spec)
        run = 0.0
        for length, curvature, rate in spec:
            # the first half of a blend belongs to the incoming segment, the rest to the next
            pieces.extend(_split_at(s, length, x, y, yaw, curvature, rate, half - run, j,
                                    (j + 1) % segment_count if closed else j + 1))
            run += length
            s += length
            x, y, yaw = pieces[-1].end_pose()
    if not pieces:
        raise ValueError("the path has zero length")
    return CornerPath(tuple(pieces), closed)


def _split_at(
    s: float, length: float, x: float, y: float, yaw: float, curvature: float, rate: float,
    cut: float, segment_before: int, segment_after: int,
) -> list[PathPiece]:
    """A piece, split in two at local arc length ``cut`` when 0 < cut < length."""
    if cut <= FIT_TOLERANCE:
        return [PathPiece(s, length, x, y, yaw, curvature, rate, segment_after)]
    if cut >= length - FIT_TOLERANCE:
        return [PathPiece(s, length, x, y, yaw, curvature, rate, segment_before)]
    first = PathPiece(s, cut, x, y, yaw, curvature, rate, segment_before)
    x1, y1, yaw1 = first.end_pose()
    second = PathPiece(s + cut, length - cut, x1, y1, yaw1, curvature + rate * cut, rate,
                       segment_after)
    return [first, second]


def _per_waypoint(name: str, value: float | Sequence[float], count: int) -> np.ndarray:
    array = np.atleast_1d(np.asarray(value, dtype=np.float64))
    if array.size == 1:
        array = np.full(count, float(array[0]))
    if array.shape != (count,):
        raise ValueError(f"{name} must be one number or one per waypoint ({count})")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite")
    return array


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
