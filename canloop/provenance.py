"""Provenance of a run (recorded in run.json): what produced it, so that a result can be
traced and a replay can tell when it runs against another build."""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import platform
import subprocess
from pathlib import Path

from canloop import __version__

REPOSITORY = Path(__file__).resolve().parents[1]
LIBRARIES = ("numpy", "fmpy", "python-can", "cantools", "matplotlib")


def file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@functools.cache
def dbc_sha256() -> str:
    """SHA-256 of ``dbc/canloop.dbc``, the frame layout every log is written with."""
    from dbc import DBC_PATH

    return file_sha256(DBC_PATH)


@functools.cache
def git_commit() -> dict[str, object] | None:
    """{"commit": sha, "dirty": bool} of the checkout canloop runs from, None if not a git
    checkout (an installed wheel) or git is missing."""
    if not (REPOSITORY / ".git").exists():
        return None
    try:
        sha = subprocess.run(["git", "-C", str(REPOSITORY), "rev-parse", "HEAD"],
                             capture_output=True, text=True, timeout=10, check=True).stdout
        status = subprocess.run(["git", "-C", str(REPOSITORY), "status", "--porcelain",
                                 "--untracked-files=no"],
                                capture_output=True, text=True, timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": sha.strip(), "dirty": bool(status.strip())}


def _version(distribution: str) -> str | None:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None


@functools.cache
def _static() -> dict[str, object]:
    from fmu import model_description
    from fmu.build import source_hash

    return {
        "canloop_version": __version__,
        "git": git_commit(),
        "fmu_guid": {f"fmi{v}": model_description.instantiation_token(v) for v in (2, 3)},
        "fmu_source_sha256": {f"fmi{v}": source_hash(v) for v in (2, 3)},
        "dbc_sha256": dbc_sha256(),
        "python": platform.python_version(),
        "libraries": {name: _version(name) for name in LIBRARIES},
        "platform": platform.platform(),
        "machine": platform.machine(),
    }


_command: list[str] = []


def set_command(argv: list[str]) -> None:
    """The command line of this invocation (``canloop.cli.main`` records it)."""
    _command[:] = ["canloop", *argv]


def provenance(scenario: object | None = None) -> dict[str, object]:
    """The provenance block of run.json (the scenario file's hash when it has one)."""
    info = dict(_static())
    info["command"] = list(_command) or None
    source = getattr(scenario, "source_text", None)
    if isinstance(source, str):
        info["scenario_sha256"] = hashlib.sha256(source.encode()).hexdigest()
    return info
