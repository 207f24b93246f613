"""The example plug-in of tests/data/plugin_example made importable as an installed
distribution: its package copied into a temporary site directory with a generated
``*.dist-info`` (METADATA, entry_points.txt from its pyproject.toml), that directory put on
sys.path and PYTHONPATH. That is what ``pip install`` leaves behind for importlib.metadata,
without a build backend (installing with pip needs ``wheel`` and takes ~15 s here).
"""

from __future__ import annotations

import importlib
import os
import shutil
import sys
import tomllib
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parent / "data" / "plugin_example"
PACKAGE = "canloop_plugin_example"


def install_example(site: Path) -> str:
    """Install the example into ``site``; returns its entry-point name."""
    project = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())["project"]
    shutil.copytree(EXAMPLE / PACKAGE, site / PACKAGE)
    dist_name = project["name"].replace("-", "_")
    info = site / f"{dist_name}-{project['version']}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {project['name']}\nVersion: {project['version']}\n"
    )
    entry_points = project["entry-points"]["canloop.laws"]
    lines = ["[canloop.laws]", *(f"{name} = {target}" for name, target in entry_points.items())]
    (info / "entry_points.txt").write_text("\n".join(lines) + "\n")
    sys.path.insert(0, str(site))
    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(site), *filter(None, [os.environ.get("PYTHONPATH")])])
    importlib.invalidate_caches()
    return next(iter(entry_points))


def uninstall_example(site: Path, previous_pythonpath: str | None) -> None:
    if str(site) in sys.path:
        sys.path.remove(str(site))
    if previous_pythonpath is None:
        os.environ.pop("PYTHONPATH", None)
    else:
        os.environ["PYTHONPATH"] = previous_pythonpath
    for name in [m for m in sys.modules if m == PACKAGE or m.startswith(PACKAGE + ".")]:
        del sys.modules[name]
    importlib.invalidate_caches()
