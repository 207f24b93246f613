"""Bundled scenario files (``*.toml``); see ``core.scenario`` for the schema."""

from pathlib import Path

SCENARIO_DIR = Path(__file__).parent
