"""Replay of recorded CAN logs against controllers: the drivers (``driver``), the sample-by-
sample comparison (``compare``) and the reports (``report``); docs/replay.md."""
