"""Shared pytest fixtures. Each section belongs to one part of the project."""

from __future__ import annotations

import os

# One BLAS thread, as canloop/__init__.py sets for the application (before numpy loads).
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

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


@pytest.fixture(scope="session")
def exchange_fmus() -> dict[int, Path]:
    """The exchange FMUs (every platform, cross-compiled with Zig; cached by source hash)."""
    from fmu.build import ALL_PLATFORMS, ensure_fmu

    return {version: ensure_fmu(version, ALL_PLATFORMS) for version in (2, 3)}


@pytest.fixture(scope="session")
def exchange_dirs(exchange_fmus: dict[int, Path], tmp_path_factory: pytest.TempPathFactory
                  ) -> dict[int, Path]:  # fmt: skip
    """The exchange FMUs unzipped, by FMI version."""
    import zipfile

    dirs = {}
    for version, path in exchange_fmus.items():
        dirs[version] = tmp_path_factory.mktemp(f"exchange-fmi{version}")
        with zipfile.ZipFile(path) as archive:
            archive.extractall(dirs[version])
    return dirs


# --- end of plant FMU fixtures -------------------------------------------------------------
