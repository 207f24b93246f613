"""The one rule for tests that need the shared reference data (``../shared/data``, never in
the repository): files are found through ``core.scenario.find_data_file`` (the documented
lookup: ``$CANLOOP_DATA_DIR``, then ``../shared/data`` beside the checkout, then beside the
working directory). A missing file skips the test, or fails it when ``CANLOOP_REQUIRE_DATA=1``
(set by ``.ci/run``), so CI cannot pass with the data's claims unchecked.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from core.scenario import find_data_file

REQUIRE_DATA_VARIABLE = "CANLOOP_REQUIRE_DATA"
AUTHORS_FILE_NAME = "planner_references_100ms.txt"


def data_required() -> bool:
    return os.environ.get(REQUIRE_DATA_VARIABLE, "") not in ("", "0")


def missing_data(what: str) -> None:
    """Skip, or fail when the data is required."""
    message = f"{what} is absent (looked in $CANLOOP_DATA_DIR and ../shared/data)"
    if data_required():
        pytest.fail(f"{message}, and {REQUIRE_DATA_VARIABLE}=1")
    pytest.skip(message)


def require_shared_file(name: str) -> Path:
    """The shared data file ``name``; skips or fails (see the module docstring) if absent."""
    path = find_data_file(name)
    if path is None:
        missing_data(f"shared data file {name}")
    assert path is not None
    return path
