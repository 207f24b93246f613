"""``python -m canloop``: the same as the ``canloop`` executable."""

from canloop.cli import run

run()
