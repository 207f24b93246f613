"""Shared pytest fixtures. Each section belongs to one part of the project."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

# --- hypothesis: never depend on wall-clock speed; reproducible examples in CI -------------

settings.register_profile("canloop", deadline=None)
settings.register_profile("ci", deadline=None, derandomize=True, print_blob=True)
settings.load_profile("ci" if os.environ.get("CI") == "true" else "canloop")

# --- plant FMU fixtures (fmu/) -------------------------------------------------------------


@pytest.fixture(scope="session")
def fmu_paths() -> dict[int, Path]:
    """The built plant FMUs by FMI version (compiled once, cached by source hash)."""
    from fmu.build import ensure_fmu

    return {version: ensure_fmu(version) for version in (2, 3)}


# --- end of plant FMU fixtures -------------------------------------------------------------
