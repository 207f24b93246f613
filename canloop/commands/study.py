"""``canloop study SPEC -o DIR``: every cell of a study spec on a local process pool or a Dask
cluster; a table (Parquet + CSV), summary.md and report.html (docs/study.md)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "study", help="seeded sweep of scenarios x laws x seeds x plant variants, with report",
        description=__doc__,
    )  # fmt: skip
    parser.add_argument("spec", type=Path, help="study spec (TOML, see docs/study.md)")
    parser.add_argument("-o", "--out", type=Path, help="output folder (required unless --check)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="worker processes of the local pool (default: CPU count)")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT|local",
                        help="run on a Dask distributed cluster instead of the local pool")
    parser.add_argument("--connect-timeout", type=float, default=5.0, metavar="SECONDS",
                        help="give up reaching the scheduler after this long (default 5)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the study in DIR: skip the cells already there")
    parser.add_argument("--check", action="store_true",
                        help="validate the spec and print its cell count; run nothing")
    parser.add_argument("--flush-rows", type=int, default=200, metavar="N",
                        help="rows per part file written to DIR/parts (default 200)")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from canloop.study.backends import DaskBackend, LocalPool
    from canloop.study.engine import run_study
    from canloop.study.spec import load_spec
    from core.errors import CanloopError

    spec = load_spec(args.spec)
    if args.check:
        print(f"{args.spec}: {len(spec.cells)} cells, {len(spec.laws)} laws "
              f"({', '.join(law.label for law in spec.laws)}); swept: "
              f"{', '.join(spec.swept) or 'nothing'}")
        return 0
    if args.out is None:
        raise CanloopError("-o/--out is required (the study's output folder)")
    if args.jobs < 1:
        raise CanloopError(f"--jobs must be >= 1, got {args.jobs}")
    if args.flush_rows < 1:
        raise CanloopError(f"--flush-rows must be >= 1, got {args.flush_rows}")
    if args.connect_timeout <= 0:
        raise CanloopError("--connect-timeout must be > 0")
    backend: DaskBackend | LocalPool
    if args.scheduler:
        backend = DaskBackend(args.scheduler, args.jobs, retries=spec.retries,
                              timeout=args.connect_timeout)
    else:
        backend = LocalPool(args.jobs, retries=spec.retries)
    outcome = run_study(spec, args.out, backend, resume=args.resume, progress=not args.quiet,
                        flush_rows=args.flush_rows)
    print(f"{outcome.ran} cells run ({outcome.failures} did not finish), {outcome.skipped} "
          f"already done; table: {outcome.table}; report: {args.out / 'report.html'}")
    if outcome.interrupted:
        print("canloop: study interrupted; partial table written (continue with --resume)",
              file=sys.stderr)
        return 130
    return 0
