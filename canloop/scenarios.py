"""Scenarios as the application loads them: ``core.scenario`` checked against the FMU's
parameter table and the law registry (the rules the core layer is given, not imports)."""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from controllers.registry import LAWS, default_gains, default_options, make_controller
from core.errors import CanloopError
from core.scenario import LawSpec, Scenario, ScenarioRules
from core.scenario import load_scenario as _load_scenario
from core.scenario.loader import check_plant_overrides
from fmu.variables import BY_NAME, PARAMETERS

#: Parameters the controllers or the plant's physics need strictly positive (the FMU's table
#: only says >= 0): one message for a negative value and for 0.
POSITIVE_PARAMETERS = frozenset({"wheelbase", "mass", "yaw_inertia", "integration_step"})
#: Integer parameters the plant reads as unsigned: a negative value would wrap.
NON_NEGATIVE_INTEGERS = frozenset({"seed"})


@dataclass(frozen=True)
class ParameterRule:
    """One FMU parameter as the loader checks it (``fmu.variables`` plus the rules above)."""

    kind: str
    unit: str
    min: float | None
    max: float | None
    positive: bool = False
    lower_text: str = ""
    upper_text: str = ""

    def lower_bound_text(self) -> str:
        return self.lower_text or (f">= {self.min:g}" if self.min is not None else "")

    def upper_bound_text(self) -> str:
        return self.upper_text or (f"<= {self.max:g}" if self.max is not None else "")


def scenario_rules() -> ScenarioRules:
    """The plant parameters of ``fmu.variables`` and every registered law."""
    parameters = {}
    for name in PARAMETERS:
        v = BY_NAME[name]
        if name in NON_NEGATIVE_INTEGERS and v.min is None:
            parameters[name] = ParameterRule(v.kind, v.unit, 0, v.max)
            continue
        parameters[name] = ParameterRule(
            v.kind, v.unit, v.min, v.max, name in POSITIVE_PARAMETERS,
            v.lower_bound_text() if v.min is not None else "",
            v.upper_bound_text() if v.max is not None else "",
        )  # fmt: skip
    return ScenarioRules(
        plant_parameters=parameters,
        laws={
            law: LawSpec(gains=tuple(default_gains(law)), options=default_options(law))
            for law in LAWS  # the bundled laws and every plug-in registered so far
        },
    )


def _check_controllers(scenario: Scenario) -> None:
    """The scenario's gains and options as the laws take them; errors name file and key."""
    where = scenario.source or scenario.name
    for law, gains in scenario.gains.items():
        try:
            make_controller(law, gains=gains)
        except (ValueError, TypeError) as error:
            name = next((g for g in gains if re.search(rf"\b{re.escape(g)}\b", str(error))),
                        None)
            key = f"gains.{law}.{name}" if name else f"gains.{law}"
            raise CanloopError(f"{where}: {key}: {error}") from None
    for law, options in scenario.controller_options.items():
        try:
            make_controller(law, options=options)
        except (ValueError, TypeError) as error:
            name = next((o for o in options if re.search(rf"\b{re.escape(o)}\b", str(error))),
                        None)
            key = f"controller_options.{law}.{name}" if name else f"controller_options.{law}"
            raise CanloopError(f"{where}: {key}: {error}") from None


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A bundled scenario by name or a TOML file by path, checked against :func:`scenario_rules`
    and the laws themselves."""
    scenario = _load_scenario(name_or_path, scenario_rules())
    _check_controllers(scenario)
    return scenario


def check_overrides(values: Mapping[str, object],
                    what: str = "--set") -> dict[str, float | int | bool]:  # fmt: skip
    """``--set``/``--seed`` values held to the same rules as a scenario's [plant] table."""
    return check_plant_overrides(values, scenario_rules(), what)
