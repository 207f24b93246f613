"""Bundled scenario files (``*.toml``); see ``canloop.scenario`` for the schema."""

from pathlib import Path

SCENARIO_DIR = Path(__file__).parent
