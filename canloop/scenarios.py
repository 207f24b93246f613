"""Scenarios as the application loads them: ``core.scenario`` checked against the FMU's
parameter table and the law registry (the rules the core layer is given, not imports)."""

from __future__ import annotations

from pathlib import Path

from controllers.registry import LAWS, default_gains, default_options
from core.scenario import LawSpec, Scenario, ScenarioRules
from core.scenario import load_scenario as _load_scenario
from fmu.variables import BY_NAME, PARAMETERS


def scenario_rules() -> ScenarioRules:
    """The plant parameters of ``fmu.variables`` and every registered law."""
    return ScenarioRules(
        plant_parameters={name: BY_NAME[name] for name in PARAMETERS},
        laws={
            law: LawSpec(gains=tuple(default_gains(law)), options=default_options(law))
            for law in LAWS  # the bundled laws and every plug-in registered so far
        },
    )


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A bundled scenario by name or a TOML file by path, checked against :func:`scenario_rules`."""
    return _load_scenario(name_or_path, scenario_rules())
