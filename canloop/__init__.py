"""canloop: a CAN-in-the-loop bench for path-following controllers against an FMI plant."""

__version__ = "0.1.0"
