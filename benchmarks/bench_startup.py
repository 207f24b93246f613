"""Process start-up: what a `canloop controller` / `canloop plant` pays before its first frame.

    python benchmarks/bench_startup.py [--repeats 7]

Each figure is the median wall time of a fresh interpreter (``python -c ...``) importing what
a bench process imports. Baseline, in the same run: python-can and cantools imported without
canloop first, i.e. with python-can's eager ``can.io.mf4`` -> asammdf (pandas, pyarrow, sympy).
canloop defers that module until an .mf4 file is opened (core/lazy_mf4.py). Run it inside a
User-Mode Linux guest (docs/uml.md) to see the guest's cost, where every page fault and file
access is several times dearer.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from timing import median_seconds

REPO = Path(__file__).resolve().parents[1]

CASES = {
    # name: code run by a fresh interpreter
    "python alone": "pass",
    "baseline: import can, cantools (eager MF4)": "import can, cantools",
    "canloop; import can, cantools": "import canloop, can, cantools",
    "controller process imports": "import canloop.commands.controller, can_bridge.bus",
    "plant process imports": "import canloop.commands.plant, can_bridge.gateway, fmpy",
}


def start(code: str) -> None:
    subprocess.run([sys.executable, "-c", code], cwd=REPO, check=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)
    if args.repeats < 1:
        print("bench_startup: --repeats must be at least 1", file=sys.stderr)
        return 2
    start("import canloop, can, cantools, fmpy")  # warm the page cache and the .pyc files
    times = {name: median_seconds(lambda c=code: start(c), args.repeats)
             for name, code in CASES.items()}  # fmt: skip
    baseline = times["baseline: import can, cantools (eager MF4)"]
    print(f"process start-up, median of {args.repeats} (python {sys.version.split()[0]})")
    for name, seconds in times.items():
        print(f"  {name:<44} {seconds * 1000:8.0f} ms   {seconds / baseline:5.2f} of baseline")
    return 0


if __name__ == "__main__":
    sys.exit(main())
