"""``canloop compare``: both controllers on the same scenario and seed; table and overlays."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from canloop.commands.sim import add_run_arguments, overrides
from core.errors import CanloopError
from core.interrupts import deferred_interrupts


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "compare", help="run both laws on one scenario and seed; Markdown table and overlays",
        description=__doc__,
    )  # fmt: skip
    add_run_arguments(parser)
    parser.add_argument("--laws", default="lyapunov,smc",
                        help="comma-separated laws (see `canloop laws`; plug-ins too)")
    parser.add_argument("-o", "--out", type=Path, help="output folder")
    parser.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from canloop.report import default_run_dir, write_run
    from canloop.scenarios import load_scenario
    from canloop.sim import RunAbortedError, run_closed_loop
    from core.metrics import metrics_markdown, metrics_text

    gains, options, plant = overrides(args)
    file_law = None
    if args.gains is not None:  # a gains file naming its law applies to that law only
        from canloop.gains_file import read_gains_file
        from canloop.options import numeric, parse_assignments

        file_law = read_gains_file(args.gains)[0]
        cli_gains = numeric(parse_assignments(args.gain, "gain"), "gain")
        cli_options = parse_assignments(args.option, "option")
    laws = [law.strip() for law in args.laws.split(",") if law.strip()]
    if not laws:
        raise CanloopError("--laws is empty")
    from canloop.laws import resolve_law

    for law in laws:
        resolve_law(law)
    scenario = load_scenario(args.scenario)
    out = args.out or default_run_dir(scenario.name, "compare")
    results = {}
    with deferred_interrupts():
        for law in laws:
            try:
                law_gains, law_options = gains, options
                if file_law is not None and law != file_law:
                    law_gains, law_options = cli_gains, cli_options
                result = run_closed_loop(
                    scenario, law, gains=law_gains, options=law_options, plant_overrides=plant,
                    fmi_version=args.fmi_version, steps=args.steps,
                )  # fmt: skip
            except RunAbortedError as aborted:
                folder = write_run(out / law, aborted.result, plots=not args.no_plots)  # type: ignore[arg-type]
                raise CanloopError(f"{law}: {aborted} (partial run in {folder})") from None
            except ValueError as error:
                raise CanloopError(str(error)) from None
            write_run(out / law, result, plots=not args.no_plots)
            results[law] = result
            if not result.completed:
                break
    table = {law: r.metrics for law, r in results.items()}
    title = f"{scenario.name}: " + " vs ".join(results)
    (out / "comparison.md").write_text(metrics_markdown(table, title))
    if not args.no_plots:
        from canloop.plots import plot_runs

        plot_runs({law: r.columns for law, r in results.items()}, out / "plots", title)
    print(metrics_text(table), end="")
    print(f"comparison: {out / 'comparison.md'}")
    if not all(r.completed for r in results.values()) or len(results) < len(laws):
        print("canloop: comparison interrupted; partial results written", file=sys.stderr)
        return 130
    return 0
