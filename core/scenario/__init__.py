"""Scenarios: the model of one run's setting (``model``) and its TOML loader (``loader``)."""

from __future__ import annotations

from core.scenario.loader import (
    DERIVED_PLANT_PARAMETERS,
    REFERENCE_FORMATS,
    LawSpec,
    ParameterSpec,
    ScenarioRules,
    list_scenarios,
    load_scenario,
)
from core.scenario.model import (
    DATA_DIR_VARIABLE,
    FileReference,
    InitialOffset,
    PlausibilityLimits,
    Scenario,
    WaypointReference,
    find_data_file,
    shared_data_dirs,
)
from core.scenario.random_path import (
    RandomPathBounds,
    generate_path,
    is_random_name,
    parse_random_name,
    random_name,
)

__all__ = [
    "DATA_DIR_VARIABLE",
    "DERIVED_PLANT_PARAMETERS",
    "REFERENCE_FORMATS",
    "FileReference",
    "InitialOffset",
    "LawSpec",
    "ParameterSpec",
    "PlausibilityLimits",
    "RandomPathBounds",
    "Scenario",
    "ScenarioRules",
    "WaypointReference",
    "find_data_file",
    "generate_path",
    "is_random_name",
    "list_scenarios",
    "load_scenario",
    "parse_random_name",
    "random_name",
    "shared_data_dirs",
]
