"""Shared pytest fixtures. Each section belongs to one part of the project."""

from __future__ import annotations

from pathlib import Path

import pytest

# --- plant FMU fixtures (fmu/) -------------------------------------------------------------


@pytest.fixture(scope="session")
def fmu_paths() -> dict[int, Path]:
    """The built plant FMUs by FMI version (compiled once, cached by source hash)."""
    from fmu.build import ensure_fmu

    return {version: ensure_fmu(version) for version in (2, 3)}


# --- end of plant FMU fixtures -------------------------------------------------------------
