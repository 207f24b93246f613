"""What the scripts that run INSIDE a UML guest share (tests/uml_*_checks.py): starting
``canloop`` commands, a finished process as a result, and running the checks into one JSON
file. The host-side half is tests/uml_support.py."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path

PROCESS_TIMEOUT = 900.0  # s per bench process; generous for a loaded host
STARTUP_TIMEOUT = 600.0  # s for a process that is still importing (a slow guest)

Check = Callable[[], dict[str, object]]


def canloop(command: str, *args: str) -> list[str]:
    """``python -m canloop COMMAND ARGS``; a ``run`` waits up to STARTUP_TIMEOUT for the
    controller process it spawns (Python starts slowly in the guest: 20 s and more)."""
    wait = ["--startup-timeout", repr(STARTUP_TIMEOUT)] if command == "run" else []
    return [sys.executable, "-m", "canloop", command, *wait, *args]


def completed(proc: subprocess.Popen[str] | subprocess.CompletedProcess[str], stdout: str,
              stderr: str) -> dict[str, object]:  # fmt: skip
    return {"returncode": proc.returncode, "stdout": stdout, "stderr": stderr}


def run_checks(checks: Mapping[str, Check], only: set[str] | None = None) -> int:
    """The script's main: ``sys.argv`` is ``RESULT.json WORK_DIR`` (``checks`` close over the
    work dir); run each check (or those in ``only``), record what it returned -- or the error
    it raised, which fails that check's host-side tests only -- and its guest seconds."""
    result_path = Path(sys.argv[1])
    os.environ["PYTHONUNBUFFERED"] = "1"
    results: dict[str, dict[str, object]] = {}
    for name, check in checks.items():
        if only and name not in only:
            continue
        started = time.monotonic()
        try:
            results[name] = check()
        except Exception as error:  # recorded, then asserted on by the host-side test
            results[name] = {"error": f"{type(error).__name__}: {error}"}
        results[name]["guest_seconds"] = time.monotonic() - started
    result_path.write_text(json.dumps(results, indent=1))
    return 0

