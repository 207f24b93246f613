"""``canloop plot RUN``: the paper's Fig. 10-12 as PNGs from a run folder."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("plot", help="PNGs of a run (paper Fig. 10-12)",
                                   description=__doc__)
    parser.add_argument("run", type=Path, help="run folder written by sim/run")
    parser.add_argument("-o", "--out", type=Path, help="output folder (default RUN/plots)")
    parser.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from canloop.plots import plot_runs
    from core.runlog import read_signals

    columns = read_signals(args.run)
    info_path = args.run / "run.json"
    title = str(args.run.name)
    if info_path.is_file():
        try:
            info = json.loads(info_path.read_text())
            title = f"{info.get('scenario')}, {info.get('law')}"
        except json.JSONDecodeError:
            pass
    for path in plot_runs({title: columns}, args.out or args.run / "plots", title):
        print(path)
    return 0
