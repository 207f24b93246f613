"""An example canloop control-law plug-in (see canloop's docs/controllers.md)."""
