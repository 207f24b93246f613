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
    law = None
    if info_path.is_file():
        try:
            info = json.loads(info_path.read_text())
            title = f"{info.get('scenario')}, {info.get('law')}"
            law = info.get("law")
        except json.JSONDecodeError:
            pass
    if law is not None:
        from canloop.laws import resolve_law
        from core.errors import CanloopError

        try:
            resolve_law(str(law))  # a plug-in's declared sliding_surfaces
        except CanloopError:
            law = None  # not installed here: judged by its s1/s2 columns
    for path in plot_runs({title: columns}, args.out or args.run / "plots", title,
                          laws={title: law}):  # fmt: skip
        print(path)
    return 0
