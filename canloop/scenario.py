"""Scenario files (``scenarios/*.toml``): the reference, limits, plant parameters, noise and
seed, initial offset and controller overrides of one run. Schema: docs/scenarios.md.

Every error in a file is reported as a :class:`canloop.errors.CanloopError` with one line
naming the file and the field, e.g. ``paper.toml: limits.max_speed: must be > 0, got -3``.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from canloop.errors import CanloopError
from canloop.reference_io import read_authors_file, read_reference_csv
from controllers.planner import (
    DEFAULT_CORNER_RADIUS,
    DEFAULT_TRANSITION_LENGTH,
    DEFAULT_TS,
    SpeedLimits,
    plan_reference,
)
from controllers.reference import ReferenceTrajectory, wrap_angle
from controllers.registry import default_gains, default_options
from controllers.types import VehiclePose
from fmu.variables import BY_NAME, PARAMETERS
from scenarios import SCENARIO_DIR

#: Control laws that take gain and option overrides.
LAWS: tuple[str, ...] = ("lyapunov", "smc")
#: Formats of reference files.
REFERENCE_FORMATS: tuple[str, ...] = ("csv", "authors")
#: Plant parameters a scenario may not set: the loop derives them from initial_offset.
DERIVED_PLANT_PARAMETERS: tuple[str, ...] = ("x0", "y0", "yaw0", "speed0")
#: Environment variable naming an extra directory searched for reference files.
DATA_DIR_VARIABLE = "CANLOOP_DATA_DIR"

_TOP_KEYS = ("name", "description", "ts", "duration", "reference", "limits", "plant",
             "initial_offset", "gains", "controller_options")
_WAYPOINT_KEYS = ("waypoints", "closed", "laps", "corner_radius", "transition_length",
                  "start_speed", "end_speed", "segment_max_speed")
_FILE_KEYS = ("file", "format", "start_column")
_LIMIT_KEYS = ("max_speed", "max_accel", "max_decel", "max_lateral_accel")
_OFFSET_KEYS = ("longitudinal", "lateral", "heading", "speed")


@dataclass(frozen=True)
class WaypointReference:
    """A reference planned from waypoints (see :func:`controllers.planner.plan_reference`)."""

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


def list_scenarios() -> list[str]:
    """Names of the bundled scenarios (``scenarios/<name>.toml``)."""
    return sorted(path.stem for path in SCENARIO_DIR.glob("*.toml"))


def shared_data_dirs() -> tuple[Path, ...]:
    """Directories searched for reference files after the scenario's own directory:
    ``$CANLOOP_DATA_DIR``, then ``../shared/data`` beside the repository and the cwd."""
    candidates = []
    if os.environ.get(DATA_DIR_VARIABLE):
        candidates.append(Path(os.environ[DATA_DIR_VARIABLE]))
    repository = Path(__file__).resolve().parents[1]
    candidates.append(repository.parent / "shared" / "data")
    candidates.append(Path.cwd().resolve().parent / "shared" / "data")
    unique: list[Path] = []
    for candidate in candidates:
        if candidate not in unique:
            unique.append(candidate)
    return tuple(unique)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A bundled scenario by name (see :func:`list_scenarios`) or a TOML file by path."""
    path = _scenario_path(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise CanloopError(f"{path}: cannot read ({error})") from None
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise CanloopError(f"{path}: invalid TOML: {error}") from None
    return _Parser(path).scenario(document, text)


def _scenario_path(name_or_path: str | Path) -> Path:
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or text.endswith(".toml") or os.sep in text or "/" in text:
        path = Path(name_or_path)
        if not path.is_file():
            raise CanloopError(f"scenario file {path} not found")
        return path
    bundled = SCENARIO_DIR / f"{text}.toml"
    if bundled.is_file():
        return bundled
    raise CanloopError(
        f"unknown scenario {text!r} (bundled: {', '.join(list_scenarios())}; or give a .toml path)"
    )


class _Parser:
    """Checks one parsed TOML document field by field; errors name ``file: field``."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, key: str, problem: str) -> CanloopError:
        return CanloopError(f"{self.path}: {key}: {problem}")

    # ---- generic checks
    def table(self, value: object, key: str, allowed: tuple[str, ...] | None) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(key, f"must be a table, got {_kind(value)}")
        if allowed is not None:
            for name in value:
                if name not in allowed:
                    raise self.fail(f"{key}.{name}" if key else name,
                                    f"unknown field (expected one of {', '.join(allowed)})")
        return value

    def number(self, value: object, key: str, *, minimum: float | None = None,
               positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"must be a number, got {_kind(value)}")
        number = float(value)
        if not math.isfinite(number):
            raise self.fail(key, f"must be finite, got {number}")
        if positive and number <= 0.0:
            raise self.fail(key, f"must be > 0, got {value}")
        if minimum is not None and number < minimum:
            raise self.fail(key, f"must be >= {minimum:g}, got {value}")
        return number

    def integer(self, value: object, key: str, minimum: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"must be an integer, got {_kind(value)}")
        if minimum is not None and value < minimum:
            raise self.fail(key, f"must be >= {minimum}, got {value}")
        return value

    def boolean(self, value: object, key: str) -> bool:
        if not isinstance(value, bool):
            raise self.fail(key, f"must be true or false, got {_kind(value)}")
        return value

    def string(self, value: object, key: str) -> str:
        if not isinstance(value, str):
            raise self.fail(key, f"must be a string, got {_kind(value)}")
        return value

    def numbers(self, value: object, key: str, *, positive: bool = False,
                minimum: float | None = None) -> tuple[float, ...]:
        if not isinstance(value, list) or not value:
            raise self.fail(key, f"must be a non-empty array of numbers, got {_kind(value)}")
        return tuple(self.number(item, f"{key}[{i}]", positive=positive, minimum=minimum)
                     for i, item in enumerate(value))

    def number_or_numbers(self, value: object, key: str, *, positive: bool = False,
                          minimum: float | None = None) -> float | tuple[float, ...]:
        if isinstance(value, list):
            return self.numbers(value, key, positive=positive, minimum=minimum)
        return self.number(value, key, positive=positive, minimum=minimum)

    # ---- sections
    def scenario(self, document: dict[str, Any], text: str) -> Scenario:
        self.table(document, "", _TOP_KEYS)
        name = self.string(document.get("name", self.path.stem), "name")
        description = self.string(document.get("description", ""), "description")
        ts = self.number(document.get("ts", DEFAULT_TS), "ts", positive=True)
        duration = None
        if "duration" in document:
            duration = self.number(document["duration"], "duration", positive=True)
        if "reference" not in document:
            raise self.fail("reference", "missing (a [reference] table with waypoints or file)")
        limits = self.limits(document.get("limits", {}))
        reference = self.reference(document["reference"], limits)
        return Scenario(
            name=name,
            description=description,
            ts=ts,
            duration=duration,
            reference=reference,
            limits=limits,
            plant=self.plant(document.get("plant", {})),
            initial_offset=self.initial_offset(document.get("initial_offset", {})),
            gains=self.gains(document.get("gains", {})),
            controller_options=self.controller_options(document.get("controller_options", {})),
            source=self.path,
            source_text=text,
        )

    def reference(self, value: object, limits: SpeedLimits) -> WaypointReference | FileReference:
        table = self.table(value, "reference", _WAYPOINT_KEYS + _FILE_KEYS)
        has_waypoints, has_file = "waypoints" in table, "file" in table
        if has_waypoints == has_file:
            raise self.fail("reference", "give exactly one of waypoints or file")
        if has_file:
            for key in table:
                if key not in _FILE_KEYS:
                    raise self.fail(f"reference.{key}", "only for waypoint references")
            file = self.string(table["file"], "reference.file")
            fmt = self.string(table.get("format", "csv"), "reference.format")
            if fmt not in REFERENCE_FORMATS:
                raise self.fail("reference.format",
                                f"must be one of {', '.join(REFERENCE_FORMATS)}, got {fmt!r}")
            start_column = self.integer(table.get("start_column", 1), "reference.start_column", 1)
            if fmt != "authors" and "start_column" in table:
                raise self.fail("reference.start_column", "only for format = \"authors\"")
            return FileReference(
                file=file, format=fmt,  # type: ignore[arg-type]
                start_column=start_column,
                search_dirs=(self.path.parent.resolve(), *shared_data_dirs()),
            )
        for key in table:
            if key not in _WAYPOINT_KEYS:
                raise self.fail(f"reference.{key}", "only for file references")
        raw = table["waypoints"]
        if not isinstance(raw, list) or len(raw) < 2:
            raise self.fail("reference.waypoints",
                            f"must be an array of at least 2 [x, y] points, got {_kind(raw)}")
        waypoints = []
        for i, point in enumerate(raw):
            key = f"reference.waypoints[{i}]"
            if not isinstance(point, list) or len(point) != 2:
                raise self.fail(key, f"must be an [x, y] pair of numbers, got {_kind(point)}")
            waypoints.append((self.number(point[0], key + "[0]"),
                              self.number(point[1], key + "[1]")))
        segment_max_speed = None
        if "segment_max_speed" in table:
            segment_max_speed = self.numbers(table["segment_max_speed"],
                                             "reference.segment_max_speed", positive=True)
        start_speed = self.number(table.get("start_speed", 0.0), "reference.start_speed",
                                  minimum=0.0)
        end_speed = self.number(table.get("end_speed", 0.0), "reference.end_speed", minimum=0.0)
        for key, speed in (("start_speed", start_speed), ("end_speed", end_speed)):
            if speed > limits.max_speed:
                raise self.fail(f"reference.{key}",
                                f"{speed:g} m/s exceeds limits.max_speed {limits.max_speed:g}")
        closed = self.boolean(table.get("closed", False), "reference.closed")
        laps = self.integer(table.get("laps", 1), "reference.laps", 1)
        if laps > 1 and not closed:
            raise self.fail("reference.laps", "laps > 1 needs closed = true")
        return WaypointReference(
            waypoints=tuple(waypoints),
            closed=closed,
            laps=laps,
            corner_radius=self.number_or_numbers(
                table.get("corner_radius", DEFAULT_CORNER_RADIUS), "reference.corner_radius",
                positive=True),
            transition_length=self.number_or_numbers(
                table.get("transition_length", DEFAULT_TRANSITION_LENGTH),
                "reference.transition_length", minimum=0.0),
            start_speed=start_speed,
            end_speed=end_speed,
            segment_max_speed=segment_max_speed,
        )

    def limits(self, value: object) -> SpeedLimits:
        table = self.table(value, "limits", _LIMIT_KEYS)
        defaults = SpeedLimits()
        numbers = {key: self.number(table.get(key, getattr(defaults, key)), f"limits.{key}",
                                    positive=True) for key in _LIMIT_KEYS}
        return SpeedLimits(**numbers)

    def plant(self, value: object) -> dict[str, float | int | bool]:
        table = self.table(value, "plant", None)
        parameters: dict[str, float | int | bool] = {}
        for name, item in table.items():
            key = f"plant.{name}"
            if name in DERIVED_PLANT_PARAMETERS:
                raise self.fail(key, "set by [initial_offset] and the reference, not here")
            if name not in PARAMETERS:
                raise self.fail(key, "unknown plant parameter (see fmu/variables.py PARAMETERS)")
            variable = BY_NAME[name]
            if variable.kind == "Boolean":
                parameters[name] = self.boolean(item, key)
                continue
            number: float | int
            if variable.kind in ("Integer", "Enumeration"):
                number = self.integer(item, key)
            else:
                number = self.number(item, key)
            if variable.min is not None and number < variable.min:
                bound = f"{variable.lower_bound_text()} {variable.unit}".strip()
                raise self.fail(key, f"must be {bound}, got {item}")
            if variable.max is not None and number > variable.max:
                bound = f"{variable.upper_bound_text()} {variable.unit}".strip()
                raise self.fail(key, f"must be {bound}, got {item}")
            parameters[name] = number
        return parameters

    def initial_offset(self, value: object) -> InitialOffset:
        table = self.table(value, "initial_offset", _OFFSET_KEYS)
        values = {key: self.number(table.get(key, 0.0), f"initial_offset.{key}")
                  for key in _OFFSET_KEYS}
        if abs(values["heading"]) >= 180.0:
            raise self.fail("initial_offset.heading",
                            f"must be in (-180, 180) degrees, got {values['heading']:g}")
        values["heading"] = math.radians(values["heading"])
        return InitialOffset(**values)

    def gains(self, value: object) -> dict[str, dict[str, float]]:
        table = self.table(value, "gains", LAWS)
        result: dict[str, dict[str, float]] = {}
        for law, gains in table.items():
            entries = self.table(gains, f"gains.{law}", tuple(default_gains(law)))
            result[law] = {name: self.number(item, f"gains.{law}.{name}")
                           for name, item in entries.items()}
        return result

    def controller_options(self, value: object) -> dict[str, dict[str, object]]:
        table = self.table(value, "controller_options", LAWS)
        result: dict[str, dict[str, object]] = {}
        for law, options in table.items():
            defaults = default_options(law)
            entries = self.table(options, f"controller_options.{law}", tuple(defaults))
            checked: dict[str, object] = {}
            for name, item in entries.items():
                key = f"controller_options.{law}.{name}"
                default = defaults[name]
                if isinstance(default, bool):
                    checked[name] = self.boolean(item, key)
                elif isinstance(default, str):
                    checked[name] = self.string(item, key)
                elif isinstance(default, int):
                    checked[name] = self.integer(item, key)
                else:
                    checked[name] = self.number(item, key)
            result[law] = checked
        return result

def _kind(value: object) -> str:
    """Short description of a TOML value for error messages."""
    names = {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
             list: "an array", dict: "a table"}
    kind = names.get(type(value), type(value).__name__)
    if isinstance(value, str | int | float) and not isinstance(value, bool):
        return f"{kind} {value!r}"
    if isinstance(value, bool):
        return f"{kind} ({str(value).lower()})"
    return kind

