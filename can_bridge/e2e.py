"""Moved to ``can_bridge.codec.e2e`` (counter state machine) and ``can_bridge.codec.crc``;
kept so that ``from can_bridge import e2e`` keeps working until every import is updated."""

from can_bridge.codec.e2e import *  # noqa: F403
from can_bridge.codec.e2e import __all__  # noqa: F401
