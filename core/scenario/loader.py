"""Scenario files (``scenarios/*.toml``) -> :class:`core.scenario.model.Scenario`.

Every error in a file is reported as a :class:`core.errors.CanloopError` with one line naming
the file and the field, e.g. ``paper.toml: limits.max_speed: must be > 0, got -3``. What the
names of plant parameters, laws, gains and options may be comes from :class:`ScenarioRules`,
given by the caller (the application builds them from the FMU's variable table and the law
registry, ``canloop.scenarios``), so this layer knows neither the FMU nor the controllers.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from core.errors import CanloopError
from core.fields import FieldChecks, describe
from core.planner import DEFAULT_CORNER_RADIUS, DEFAULT_TRANSITION_LENGTH, DEFAULT_TS, SpeedLimits
from core.scenario.model import (
    DEFAULT_SMOOTHING,
    REFERENCE_DERIVATIONS,
    FileReference,
    InitialOffset,
    PlausibilityLimits,
    Scenario,
    WaypointReference,
    shared_data_dirs,
)
from core.scenario.random_path import BASE_SCENARIO, is_random_name, random_scenario_text
from scenarios import SCENARIO_DIR

#: Formats of reference files.
REFERENCE_FORMATS: tuple[str, ...] = ("csv", "authors")
#: Plant parameters a scenario may not set: the loop derives them from initial_offset.
DERIVED_PLANT_PARAMETERS: tuple[str, ...] = ("x0", "y0", "yaw0", "speed0")


class ParameterSpec(Protocol):
    """What the loader checks of one plant parameter (``fmu.variables.Variable`` is one)."""

    kind: str  # "Real", "Integer", "Enumeration" or "Boolean"
    unit: str
    min: float | None
    max: float | None
    # optional ``positive: bool``: the value must be > 0 (a min of 0 excluded)

    def lower_bound_text(self) -> str:
        """The lower bound as the plant states it, e.g. '>= 0' or '> 0' (exclusive)."""
        ...

    def upper_bound_text(self) -> str:
        """The upper bound as the plant states it, e.g. '<= 25' or '< pi/2' (exclusive)."""
        ...


#: Range of an FMI Integer (a C int32): a larger value would wrap silently in the plant.
INT32_RANGE = (-(2**31), 2**31 - 1)


@dataclass(frozen=True)
class LawSpec:
    """The gains a law takes and its options with their defaults (which fix their types)."""

    gains: tuple[str, ...]
    options: Mapping[str, object]


@dataclass(frozen=True)
class ScenarioRules:
    """The names a scenario file may use: plant parameters and laws (with gains/options)."""

    plant_parameters: Mapping[str, ParameterSpec]
    laws: Mapping[str, LawSpec]


_TOP_KEYS = ("name", "description", "ts", "duration", "reference", "limits", "plant",
             "initial_offset", "gains", "controller_options", "plausibility")
_WAYPOINT_KEYS = ("waypoints", "closed", "laps", "corner_radius", "transition_length",
                  "start_speed", "end_speed", "segment_max_speed")
_FILE_KEYS = ("file", "format", "start_column", "derive", "smoothing")
_LIMIT_KEYS = ("max_speed", "max_accel", "max_decel", "max_lateral_accel")
_OFFSET_KEYS = ("longitudinal", "lateral", "heading", "speed")
_PLAUSIBILITY_KEYS = ("max_steering", "max_steering_rate", "max_speed", "max_speed_rate", "action")
PLAUSIBILITY_ACTIONS: tuple[str, ...] = ("reject", "limit")


def list_scenarios() -> list[str]:
    """Names of the bundled scenarios (``scenarios/<name>.toml``)."""
    return sorted(path.stem for path in SCENARIO_DIR.glob("*.toml"))


def load_scenario(name_or_path: str | Path, rules: ScenarioRules) -> Scenario:
    """A bundled scenario by name (see :func:`list_scenarios`), a generated one
    (``random:SEED``, see :mod:`core.scenario.random_path`) or a TOML file by path, checked
    against ``rules``."""
    if is_random_name(name_or_path):
        name = str(name_or_path)
        base = SCENARIO_DIR / f"{BASE_SCENARIO}.toml"
        text = random_scenario_text(name, base.read_text(encoding="utf-8"))
        return _Parser(Path(name), rules).scenario(tomllib.loads(text), text)
    path = _scenario_path(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise CanloopError(f"{path}: cannot read ({error})") from None
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise CanloopError(f"{path}: invalid TOML: {error}") from None
    return _Parser(path, rules).scenario(document, text)


def _scenario_path(name_or_path: str | Path) -> Path:
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or text.endswith(".toml") or os.sep in text or "/" in text:
        path = Path(name_or_path)
        if path.is_dir():
            raise CanloopError(f"scenario {path} is a directory, not a scenario file "
                               f"(give a .toml file or one of: {', '.join(list_scenarios())})")
        if not path.exists():
            raise CanloopError(f"scenario file {path} not found")
        if not path.is_file():
            raise CanloopError(f"scenario {path} is not a regular file")
        return path
    bundled = SCENARIO_DIR / f"{text}.toml"
    if bundled.is_file():
        return bundled
    raise CanloopError(
        f"unknown scenario {text!r} (bundled: {', '.join(list_scenarios())}; or give a .toml path)"
    )


class _Parser(FieldChecks):
    """Checks one parsed TOML document field by field; errors name ``file: field``."""

    def __init__(self, path: Path, rules: ScenarioRules) -> None:
        super().__init__(path)
        self.path = path
        self.rules = rules

    # ---- generic checks (the rest: core.fields)
    def numbers(self, value: object, key: str, *, positive: bool = False,
                minimum: float | None = None) -> tuple[float, ...]:
        if not isinstance(value, list) or not value:
            raise self.fail(key, f"must be a non-empty array of numbers, got {describe(value)}")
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
            plausibility=self.plausibility(document.get("plausibility", {})),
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
            derive = self.string(table.get("derive", "file"), "reference.derive")
            if derive not in REFERENCE_DERIVATIONS:
                raise self.fail("reference.derive",
                                f"must be one of {', '.join(REFERENCE_DERIVATIONS)}, "
                                f"got {derive!r}")  # fmt: skip
            smoothing = self.number(table.get("smoothing", DEFAULT_SMOOTHING),
                                    "reference.smoothing", minimum=0.0)  # fmt: skip
            if derive != "xy" and "smoothing" in table:
                raise self.fail("reference.smoothing", "only for derive = \"xy\"")
            return FileReference(
                file=file, format=fmt,  # type: ignore[arg-type]
                start_column=start_column, derive=derive,  # type: ignore[arg-type]
                smoothing=smoothing,
                search_dirs=(self.path.parent.resolve(), *shared_data_dirs()),
            )
        for key in table:
            if key not in _WAYPOINT_KEYS:
                raise self.fail(f"reference.{key}", "only for file references")
        raw = table["waypoints"]
        if not isinstance(raw, list) or len(raw) < 2:
            raise self.fail("reference.waypoints",
                            f"must be an array of at least 2 [x, y] points, got {describe(raw)}")
        waypoints = []
        for i, point in enumerate(raw):
            key = f"reference.waypoints[{i}]"
            if not isinstance(point, list) or len(point) != 2:
                raise self.fail(key, f"must be an [x, y] pair of numbers, got {describe(point)}")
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

    def plant(self, value: object, prefix: str = "plant.") -> dict[str, float | int | bool]:
        table = self.table(value, "plant", None)
        parameters: dict[str, float | int | bool] = {}
        for name, item in table.items():
            key = f"{prefix}{name}"
            if name in DERIVED_PLANT_PARAMETERS:
                raise self.fail(key, "set by [initial_offset] and the reference, not here")
            variable = self.rules.plant_parameters.get(name)
            if variable is None:
                raise self.fail(key, "unknown plant parameter (see `canloop fmu info`)")
            if variable.kind == "Boolean":
                parameters[name] = self.boolean(item, key)
                continue
            number: float | int
            unit = f" {variable.unit}" if variable.unit else ""
            if variable.kind in ("Integer", "Enumeration"):
                number = self.integer(item, key)
                low, high = INT32_RANGE
                low = low if variable.min is None else max(low, math.ceil(variable.min))
                high = high if variable.max is None else min(high, int(variable.max))
                if number < low:
                    raise self.fail(key, f"must be >= {low}, got {item}")
                if number > high:
                    raise self.fail(key, f"must be <= {high} (a 32-bit FMI Integer), got {item}")
            else:
                number = self.number(item, key)
            if getattr(variable, "positive", False) and number <= 0:
                raise self.fail(key, f"must be > 0{unit}, got {item}")
            if variable.min is not None and number < variable.min:
                raise self.fail(key, f"must be {variable.lower_bound_text()}{unit}, got {item}")
            if variable.max is not None and number > variable.max:
                raise self.fail(key, f"must be {variable.upper_bound_text()}{unit}, got {item}")
            parameters[name] = number
        return parameters

    def plausibility(self, value: object) -> PlausibilityLimits:
        table = self.table(value, "plausibility", _PLAUSIBILITY_KEYS)
        defaults = PlausibilityLimits()
        values: dict[str, Any] = {}
        for name in ("max_steering", "max_steering_rate", "max_speed", "max_speed_rate"):
            if name in table:
                values[name] = self.number(table[name], f"plausibility.{name}", positive=True)
        action = self.string(table.get("action", defaults.action), "plausibility.action")
        if action not in PLAUSIBILITY_ACTIONS:
            raise self.fail("plausibility.action",
                            f"must be one of {', '.join(PLAUSIBILITY_ACTIONS)}, got {action!r}")
        return PlausibilityLimits(**values, action=action)  # type: ignore[arg-type]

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
        table = self.table(value, "gains", tuple(self.rules.laws))
        result: dict[str, dict[str, float]] = {}
        for law, gains in table.items():
            entries = self.table(gains, f"gains.{law}", self.rules.laws[law].gains)
            result[law] = {name: self.number(item, f"gains.{law}.{name}")
                           for name, item in entries.items()}
        return result

    def controller_options(self, value: object) -> dict[str, dict[str, object]]:
        table = self.table(value, "controller_options", tuple(self.rules.laws))
        result: dict[str, dict[str, object]] = {}
        for law, options in table.items():
            defaults = self.rules.laws[law].options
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


def check_plant_overrides(
    values: Mapping[str, object], rules: ScenarioRules, what: str = "--set"
) -> dict[str, float | int | bool]:
    """Command-line plant parameters, held to the rules of a scenario's [plant] table
    (errors read ``--set: x0: set by [initial_offset] ...``)."""
    return _Parser(Path(what), rules).plant(dict(values), prefix="")

