"""The ``random`` scenario family: seeded smooth open paths at the paper's speeds.

``random:SEED`` (optionally ``random:SEED,key=value,...`` with keys of :class:`RandomPathBounds`)
names a scenario wherever a scenario name is accepted. The generator is a seeded random walk
of waypoints (``numpy.random.default_rng(SEED)``, so a name always gives the same path):

1. corner i turns by a deflection drawn uniformly from ±[min_turn, max_turn] degrees (sign
   uniform) with a radius drawn uniformly from [min_radius, max_radius] m; the planner blends
   it by clothoid (transition_length m) - arc - clothoid, so the curvature is continuous and
   |curvature| <= 1 / min_radius everywhere (a gentle corner never reaches its arc);
2. each segment is exactly as long as its two corner blends need plus a straight drawn from
   [min_straight, max_straight] m, so every blend fits;
3. the speed limit is drawn uniformly from [min_speed, max_speed] m/s; corners are added until
   the path is ``duration`` × that speed long; the run goes from rest to rest with the paper's
   acceleration limits (1.0 / 1.5 m/s², lateral 1.5 m/s², which caps the speed in the tightest
   corners at sqrt(1.5 R)), so the reference lasts a little longer than ``duration``.

Everything else (Ts, the kinematic plant, the paper's noise, the lifted steering-rate limit)
is the bundled ``paper`` scenario's; the plant's noise seed is SEED. The scenario is emitted as
TOML text and parsed by the ordinary loader, so a run folder keeps it as ``scenario.toml``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields, replace

import numpy as np

from core.errors import CanloopError
from core.path import corner_blend

#: Prefix of generated scenario names.
RANDOM_PREFIX = "random:"
#: The bundled scenario whose plant, limits and Ts the random paths share.
BASE_SCENARIO = "paper"


@dataclass(frozen=True)
class RandomPathBounds:
    """Bounds of the generator (SI; turns in degrees). Defaults: the paper's campus speeds."""

    min_radius: float = 10.0
    max_radius: float = 30.0
    min_speed: float = 1.5
    max_speed: float = 3.0
    duration: float = 60.0
    min_turn: float = 20.0
    max_turn: float = 110.0
    transition_length: float = 5.0
    min_straight: float = 5.0
    max_straight: float = 25.0

    def check(self, where: str) -> None:
        """CanloopError naming the bound when one is out of range."""
        for item in fields(self):
            value = getattr(self, item.name)
            if not math.isfinite(value) or value < 0.0:
                raise CanloopError(f"{where}: {item.name}: must be finite and >= 0, got {value:g}")
        for low, high in (("min_radius", "max_radius"), ("min_speed", "max_speed"),
                          ("min_turn", "max_turn"), ("min_straight", "max_straight")):
            if getattr(self, low) > getattr(self, high):
                raise CanloopError(f"{where}: {low}: must be <= {high} "
                                   f"({getattr(self, low):g} > {getattr(self, high):g})")
        for name in ("min_radius", "min_speed", "duration", "min_turn"):
            if getattr(self, name) <= 0.0:
                raise CanloopError(f"{where}: {name}: must be > 0")
        if self.max_turn >= 170.0:
            raise CanloopError(f"{where}: max_turn: must be < 170 degrees, got {self.max_turn:g}")


@dataclass(frozen=True)
class RandomPath:
    """One generated path: waypoints, a corner radius per waypoint, the speed limit."""

    seed: int
    waypoints: tuple[tuple[float, float], ...]
    corner_radius: tuple[float, ...]
    max_speed: float
    bounds: RandomPathBounds


def is_random_name(name: object) -> bool:
    return isinstance(name, str) and name.startswith(RANDOM_PREFIX)


def parse_random_name(name: str) -> tuple[int, RandomPathBounds]:
    """``random:SEED[,key=value...]`` -> (seed, bounds); one-line CanloopError when malformed."""
    body = name[len(RANDOM_PREFIX):]
    seed_text, *assignments = body.split(",")
    try:
        seed = int(seed_text)
    except ValueError:
        raise CanloopError(f"scenario {name!r}: expected random:SEED with an integer SEED, "
                           f"got {seed_text!r}") from None
    if seed < 0:
        raise CanloopError(f"scenario {name!r}: SEED must be >= 0")
    names = [item.name for item in fields(RandomPathBounds)]
    values: dict[str, float] = {}
    for assignment in assignments:
        key, sep, text = assignment.partition("=")
        key = key.strip()
        if not sep or key not in names:
            raise CanloopError(f"scenario {name!r}: unknown bound {key!r} "
                               f"(expected key=value with key one of {', '.join(names)})")
        try:
            values[key] = float(text)
        except ValueError:
            raise CanloopError(f"scenario {name!r}: {key}: not a number: {text!r}") from None
    bounds = replace(RandomPathBounds(), **values)
    bounds.check(f"scenario {name!r}")
    return seed, bounds


def random_name(seed: int, bounds: RandomPathBounds | None = None) -> str:
    """The canonical name of a generated scenario (bounds that differ from the defaults only)."""
    name = f"{RANDOM_PREFIX}{seed}"
    if bounds is None:
        return name
    default = RandomPathBounds()
    for item in fields(bounds):
        value = getattr(bounds, item.name)
        if value != getattr(default, item.name):
            name += f",{item.name}={value:g}"
    return name


def generate_path(seed: int, bounds: RandomPathBounds | None = None) -> RandomPath:
    """The seeded random walk of the module docstring."""
    bounds = RandomPathBounds() if bounds is None else bounds
    rng = np.random.default_rng(seed)
    max_speed = float(rng.uniform(bounds.min_speed, bounds.max_speed))
    target_length = max_speed * bounds.duration
    corners: list[tuple[float, float]] = []  # (deflection [rad], radius [m])
    tangents: list[float] = []
    straights: list[float] = [float(rng.uniform(bounds.min_straight, bounds.max_straight))]
    length = straights[0]
    while length < target_length:
        magnitude = math.radians(float(rng.uniform(bounds.min_turn, bounds.max_turn)))
        deflection = magnitude if rng.uniform() < 0.5 else -magnitude
        radius = float(rng.uniform(bounds.min_radius, bounds.max_radius))
        pieces, tangent = corner_blend(deflection, radius, bounds.transition_length)
        corners.append((deflection, radius))
        tangents.append(tangent)
        straights.append(float(rng.uniform(bounds.min_straight, bounds.max_straight)))
        length += straights[-1] + sum(piece[0] for piece in pieces)
    # segment j runs from waypoint j to j + 1; corner i sits at waypoint i + 1
    points = [(0.0, 0.0)]
    heading = 0.0
    for j, straight in enumerate(straights):
        before = tangents[j - 1] if j > 0 else 0.0
        after = tangents[j] if j < len(tangents) else 0.0
        segment = before + straight + after
        x, y = points[-1]
        points.append((x + segment * math.cos(heading), y + segment * math.sin(heading)))
        if j < len(corners):
            heading += corners[j][0]
    radii = (bounds.min_radius, *(radius for _, radius in corners), bounds.min_radius)
    rounded = tuple((round(x, 6), round(y, 6)) for x, y in points)
    return RandomPath(seed, rounded, tuple(round(r, 6) for r in radii), round(max_speed, 6),
                      bounds)


def random_scenario_text(name: str, base_text: str) -> str:
    """The TOML text of scenario ``name`` (``random:SEED[,...]``); ``base_text`` is the bundled
    base scenario's file, whose ts, limits and plant it keeps."""
    seed, bounds = parse_random_name(name)
    path = generate_path(seed, bounds)
    base = tomllib.loads(base_text)
    limits = {**base.get("limits", {}), "max_speed": path.max_speed}
    plant = {**base.get("plant", {}), "seed": seed}
    lines = [
        "# generated by core.scenario.random_path (docs/scenarios.md, 'random')",
        f"name = {_toml(name)}",
        f"description = {_toml(_describe(path))}",
        f"ts = {_toml(base.get('ts', 0.1))}",
        "",
        "[reference]",
        "waypoints = [" + ", ".join(f"[{x!r}, {y!r}]" for x, y in path.waypoints) + "]",
        "closed = false",
        f"corner_radius = {_toml(list(path.corner_radius))}",
        f"transition_length = {_toml(bounds.transition_length)}",
        "",
        "[limits]",
        *(f"{key} = {_toml(value)}" for key, value in limits.items()),
        "",
        "[plant]",
        *(f"{key} = {_toml(value)}" for key, value in plant.items()),
        "",
    ]
    return "\n".join(lines)


def _describe(path: RandomPath) -> str:
    b = path.bounds
    return (f"random smooth path, seed {path.seed}: {len(path.waypoints) - 2} corners, "
            f"R {b.min_radius:g}-{b.max_radius:g} m, v max {path.max_speed:.2f} m/s, "
            f"~{b.duration:g} s")


def _toml(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(item) for item in value) + "]"
    raise CanloopError(f"cannot write {type(value).__name__} to a generated scenario")
