"""The one rule for tests that need the User-Mode Linux vcan0 (can_bridge/uml/): skip with
the reason when UML is unusable, but FAIL when CANLOOP_REQUIRE_UML=1 (CI sets it), so a CI
run can never pass with those tests silently skipped."""

from __future__ import annotations

import os

import pytest

from can_bridge import uml


def require_uml(can_utils: bool = False) -> None:
    reason = uml.uml_available(can_utils=can_utils)
    if reason is None:
        return
    if os.environ.get("CANLOOP_REQUIRE_UML") == "1":
        pytest.fail(f"CANLOOP_REQUIRE_UML=1 but UML is unusable: {reason}")
    pytest.skip(reason)
