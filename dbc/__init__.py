"""The bench's CAN database: ``canloop.dbc`` is the single source of truth for frame layout."""

from pathlib import Path

DBC_PATH = Path(__file__).with_name("canloop.dbc")
