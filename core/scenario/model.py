"""The scenario model: the reference (planned from waypoints or read from a file), limits,
plant parameters, noise and seed, initial offset and controller overrides of one run.

The loader (``core.scenario.loader``) builds it from a TOML file; docs/scenarios.md has the
schema.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from core.errors import CanloopError
from core.planner import (
    DEFAULT_CORNER_RADIUS,
    DEFAULT_TRANSITION_LENGTH,
    SpeedLimits,
    plan_reference,
)
from core.reference import ReferenceTrajectory, wrap_angle
from core.reference_consistency import ConsistencyReport, check_consistency, rederive_from_xy
from core.reference_io import read_authors_file, read_reference_csv
from core.types import VehiclePose

#: How a file reference's v, theta, omega are obtained (FileReference.derive).
REFERENCE_DERIVATIONS = ("file", "xy")
#: Default Gaussian smoothing of x, y for derive = "xy" [s].
DEFAULT_SMOOTHING = 0.1
#: Environment variable naming an extra directory searched for reference files.
DATA_DIR_VARIABLE = "CANLOOP_DATA_DIR"


@dataclass(frozen=True)
class WaypointReference:
    """A reference planned from waypoints (see :func:`core.planner.plan_reference`)."""

    waypoints: tuple[tuple[float, float], ...]
    closed: bool = False
    laps: int = 1
    corner_radius: float | tuple[float, ...] = DEFAULT_CORNER_RADIUS
    transition_length: float | tuple[float, ...] = DEFAULT_TRANSITION_LENGTH
    start_speed: float = 0.0
    end_speed: float = 0.0
    segment_max_speed: tuple[float, ...] | None = None


@dataclass(frozen=True)
class FileReference:
    """A reference read from a file: ``file`` as written in the scenario, looked up in
    ``search_dirs`` (the scenario's directory, then the shared data directories)."""

    file: str
    format: Literal["csv", "authors"] = "csv"
    start_column: int = 1
    search_dirs: tuple[Path, ...] = ()
    #: "file": v, theta, omega as the file gives them; "xy": re-derived from the smoothed
    #: x, y (core.reference_consistency), Gaussian std ``smoothing`` [s].
    derive: Literal["file", "xy"] = "file"
    smoothing: float = 0.0

    def resolve(self) -> Path:
        """The file's path; CanloopError when it is in none of the search directories."""
        candidate = Path(self.file)
        if candidate.is_absolute():
            if candidate.is_file():
                return candidate
            raise CanloopError(f"reference file {self.file} not found")
        for directory in self.search_dirs:
            if (directory / candidate).is_file():
                return directory / candidate
        looked = ", ".join(str(d) for d in self.search_dirs) or "nowhere"
        raise CanloopError(f"reference file {self.file!r} not found (looked in {looked})")

    def available(self) -> bool:
        try:
            self.resolve()
        except CanloopError:
            return False
        return True


@dataclass(frozen=True)
class InitialOffset:
    """Initial pose of the real car relative to the first reference sample, in its frame:
    longitudinal (along the reference heading) and lateral (to its left) [m], heading
    [rad; degrees in the TOML], speed [m/s, added to the reference speed]."""

    longitudinal: float = 0.0
    lateral: float = 0.0
    heading: float = 0.0
    speed: float = 0.0


@dataclass(frozen=True)
class PlausibilityLimits:
    """What the plant accepts of a command (``[plausibility]``; can_bridge/plausibility.py).

    None means "derived by the bench": ``max_steering`` from the plant's ``steering_max``,
    ``max_speed`` from the scenario's speed limit. Rates are per second of simulated time
    (a step of one sample is rate * Ts). ``action``: ``reject`` (the command is not applied,
    counted by reason) or ``limit`` (clamped to the limit, counted).
    """

    max_steering: float | None = None  # rad, |steering command|
    max_steering_rate: float = 10.0  # rad/s, |command step| / Ts
    max_speed: float | None = None  # m/s, |speed command|
    max_speed_rate: float = 5.0  # m/s^2, increase of |speed command| / Ts (braking is free)
    action: Literal["reject", "limit"] = "reject"


@dataclass(frozen=True)
class Scenario:
    """One scenario file, validated. ``plant`` maps FMU parameter names to values."""

    name: str
    description: str
    ts: float
    duration: float | None
    reference: WaypointReference | FileReference
    limits: SpeedLimits
    plant: dict[str, float | int | bool]
    initial_offset: InitialOffset
    gains: dict[str, dict[str, float]]
    controller_options: dict[str, dict[str, object]]
    plausibility: PlausibilityLimits = field(default_factory=PlausibilityLimits)
    source: Path | None = None
    source_text: str | None = None
    _cache: dict[str, ReferenceTrajectory] = field(
        default_factory=dict, repr=False, compare=False
    )

    def build_reference(self) -> ReferenceTrajectory:
        """The reference trajectory at ``ts`` (planned or read; computed once)."""
        if "reference" not in self._cache:
            self._cache["reference"] = self._build_reference()
        return self._cache["reference"]

    def _build_reference(self) -> ReferenceTrajectory:
        where = f"{self.source or self.name}: reference"
        spec = self.reference
        try:
            if isinstance(spec, WaypointReference):
                trajectory = plan_reference(
                    spec.waypoints, self.limits, self.ts, spec.closed, spec.start_speed,
                    spec.end_speed, laps=spec.laps, corner_radius=spec.corner_radius,
                    transition_length=spec.transition_length,
                    segment_max_speed=spec.segment_max_speed,
                )
            else:
                path = spec.resolve()
                if spec.format == "authors":
                    trajectory = read_authors_file(
                        path, spec.start_column, self.ts
                    )
                else:
                    trajectory = read_reference_csv(path, self.ts)
                self._cache["file_reference"] = trajectory
                if spec.derive == "xy":
                    trajectory = rederive_from_xy(trajectory, spec.smoothing)
        except CanloopError as error:
            raise CanloopError(f"{where}: {error}") from None
        except ValueError as error:
            raise CanloopError(f"{where}: {error}") from None
        if self.duration is not None and self.duration > trajectory.duration + self.ts:
            raise CanloopError(
                f"{self.source or self.name}: duration: {self.duration:g} s is longer than the "
                f"reference ({trajectory.duration:g} s)"
            )
        return trajectory

    def reference_consistency(self) -> ConsistencyReport | None:
        """The kinematic-consistency check of a file reference as read (None if planned)."""
        if not isinstance(self.reference, FileReference):
            return None
        self.build_reference()
        return check_consistency(self._cache["file_reference"])

    def initial_pose(self) -> VehiclePose:
        """First reference sample moved by ``initial_offset`` (at rest yaw rate and steering)."""
        first = self.build_reference().sample(0)
        offset = self.initial_offset
        cos_yaw, sin_yaw = math.cos(first.yaw), math.sin(first.yaw)
        speed = first.speed + offset.speed
        if speed < 0.0:
            raise CanloopError(
                f"{self.source or self.name}: initial_offset.speed: the initial speed would be "
                f"{speed:g} m/s (< 0)"
            )
        return VehiclePose(
            x=first.x + offset.longitudinal * cos_yaw - offset.lateral * sin_yaw,
            y=first.y + offset.longitudinal * sin_yaw + offset.lateral * cos_yaw,
            yaw=wrap_angle(first.yaw + offset.heading),
            speed=speed,
        )


def shared_data_dirs() -> tuple[Path, ...]:
    """Directories searched for reference files after the scenario's own directory:
    ``$CANLOOP_DATA_DIR``, then ``../shared/data`` beside the repository and the cwd."""
    candidates = []
    if os.environ.get(DATA_DIR_VARIABLE):
        candidates.append(Path(os.environ[DATA_DIR_VARIABLE]))
    repository = Path(__file__).resolve().parents[2]
    candidates.append(repository.parent / "shared" / "data")
    candidates.append(Path.cwd().resolve().parent / "shared" / "data")
    unique: list[Path] = []
    for candidate in candidates:
        if candidate not in unique:
            unique.append(candidate)
    return tuple(unique)


def find_data_file(name: str) -> Path | None:
    """The shared data file ``name`` in the first of :func:`shared_data_dirs` holding it."""
    for directory in shared_data_dirs():
        candidate = directory / name
        if candidate.is_file():
            return candidate
    return None
