"""``canloop plot RUN``: the paper's Fig. 10-12 as PNGs from a run folder, or the overlays of
a ``canloop compare`` folder (one curve per law).

A folder whose writing was cut short (no run.json) or whose signals.csv is shorter than its
run.json records is refused; an interrupted run is drawn with "INTERRUPTED" in the title.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from core.errors import CanloopError


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("plot", help="PNGs of a run or a compare folder (Fig. 10-12)",
                                   description=__doc__,
                                   formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("run", type=Path, help="run folder written by sim/run, or a compare folder")
    parser.add_argument("-o", "--out", type=Path, help="output folder (default RUN/plots)")
    parser.add_argument("--json", action="store_true", help="print the written files as JSON")
    parser.set_defaults(func=_main)


def _load(folder: Path) -> tuple[str, dict, dict]:
    """(curve label, columns, run.json) of one checked run folder."""
    from canloop.report import run_title
    from core.runlog import check_rows, check_run_folder, read_signals

    info = check_run_folder(folder)
    columns = read_signals(folder)
    check_rows(folder, info, len(columns["t"]))
    completed = info.get("completed", True) is not False
    if not completed:
        print(f"canloop: warning: {folder}: partial run (interrupted after "
              f"{info.get('samples_recorded', len(columns['t']))} of "
              f"{info.get('samples_planned', '?')} samples)", file=sys.stderr)
    label = str(info.get("law") or folder.name)
    title = run_title(str(info.get("scenario")), label, completed, info.get("quantized"))
    return label, columns, {**info, "_title": title}


def _installed_law(law: object) -> str | None:
    """The run's law if it resolves here (a plug-in declares its sliding surfaces), else None:
    then the plots judge by the run's s1/s2 columns."""
    if law is None:
        return None
    from canloop.laws import resolve_law

    try:
        resolve_law(str(law))
    except CanloopError:
        return None
    return str(law)


def _main(args: argparse.Namespace) -> int:
    import json

    from canloop.plots import plot_runs

    folder: Path = args.run
    laws: dict[str, str | None] = {}
    if not folder.is_dir():
        raise CanloopError(f"{folder}: no such run folder")
    runs: dict[str, dict] = {}
    if (folder / "signals.csv").is_file() or (folder / "run.json").is_file():
        label, columns, info = _load(folder)
        runs[label] = columns
        laws[label] = _installed_law(info.get("law"))
        title = info["_title"]
    else:  # a compare folder: one run folder per law
        members = sorted(p.parent for p in folder.glob("*/run.json"))
        members += sorted(p.parent for p in folder.glob("*/signals.csv")
                          if not (p.parent / "run.json").is_file())
        if not members:
            raise CanloopError(f"{folder}: neither a run folder (signals.csv, run.json) nor a "
                               "compare folder (one run folder per law)")
        infos = []
        for member in members:
            label, columns, info = _load(member)
            runs[label] = columns
            laws[label] = _installed_law(info.get("law"))
            infos.append(info)
        scenarios = sorted({str(i.get("scenario")) for i in infos})
        title = f"{', '.join(scenarios)}: " + " vs ".join(runs)
        if any(i.get("completed") is False for i in infos):
            title += " (INTERRUPTED: partial run)"
    out = args.out or folder / "plots"
    if out.exists() and not out.is_dir():
        raise CanloopError(f"-o {out}: exists and is not a folder")
    written = plot_runs(runs, out, title, laws=laws)
    if args.json:
        print(json.dumps({"plots": [str(p) for p in written], "runs": list(runs)}))
    else:
        for path in written:
            print(path)
    return 0
