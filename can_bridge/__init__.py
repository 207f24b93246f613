"""CAN edge of the bench: DBC codec with AUTOSAR E2E, buses, plant gateway, controller node."""

from core import lazy_mf4 as _lazy_mf4

_lazy_mf4.install()  # python-can's MF4 module on first use (core/lazy_mf4.py)
