"""``canloop sim``: the closed loop without CAN (plant FMU + reference + controller, lockstep)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from canloop.laws import LAW_HELP, law_argument
from canloop.options import numeric, parse_assignments
from core.errors import CanloopError
from core.interrupts import deferred_interrupts
from core.metrics import metrics_text


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared by ``sim``, ``compare`` and ``run``."""
    parser.add_argument("--scenario", required=True, help="bundled scenario name or TOML path")
    parser.add_argument("--gains", type=Path, metavar="FILE",
                        help="gains TOML (`canloop tune` writes one); --gain/--option win")
    parser.add_argument("--gain", action="append", metavar="NAME=VALUE", help="gain override")
    parser.add_argument(
        "--option", action="append", metavar="NAME=VALUE", help="controller option override"
    )
    parser.add_argument(
        "--set", action="append", metavar="PARAM=VALUE", dest="plant_set",
        help="plant FMU parameter override (see `canloop fmu info`)",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, help="plant noise seed (overrides the scenario)")
    parser.add_argument("--steps", type=int, help="stop after this many samples")
    parser.add_argument("--fmi-version", type=int, choices=(2, 3), default=2)
    parser.add_argument("--no-plots", action="store_true", help="skip the PNGs")


def overrides(args: argparse.Namespace) -> tuple[dict, dict, dict]:
    gains, options = gains_file_overrides(args, getattr(args, "law", None))
    gains.update(numeric(parse_assignments(args.gain, "gain"), "gain"))
    options.update(parse_assignments(args.option, "option"))
    plant = parse_assignments(args.plant_set, "plant parameter")
    if args.seed is not None:
        plant["seed"] = args.seed
    if args.steps is not None and args.steps <= 0:
        raise CanloopError("--steps must be positive")
    return gains, options, plant


def gains_file_overrides(args: argparse.Namespace, law: str | None) -> tuple[dict, dict]:
    """(gains, options) of ``--gains FILE`` (empty without one), checked against ``law``."""
    if getattr(args, "gains", None) is None:
        return {}, {}
    from canloop.gains_file import read_gains_file

    _, gains, options = read_gains_file(args.gains, law)
    return gains, options


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sim", help="closed loop without CAN: plant FMU + reference + controller, lockstep",
        description=__doc__,
    )  # fmt: skip
    add_run_arguments(parser)
    parser.add_argument("--law", type=law_argument, default="lyapunov", help=LAW_HELP)
    parser.add_argument(
        "--quantize", action="store_true",
        help="pass measurement, reference and command through the DBC's resolutions",
    )  # fmt: skip
    parser.add_argument("-o", "--out", type=Path, help="run folder (default runs/<stamp>-...)")
    parser.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from canloop.report import default_run_dir, reference_note, write_run
    from canloop.scenarios import load_scenario
    from canloop.sim import RunAbortedError, run_closed_loop

    gains, options, plant = overrides(args)
    scenario = load_scenario(args.scenario)
    note = reference_note(scenario)
    if note is not None:
        print(note, file=sys.stderr)
    out = args.out or default_run_dir(scenario.name, args.law)
    with deferred_interrupts():
        try:
            result = run_closed_loop(
                scenario, args.law, gains=gains, options=options, plant_overrides=plant,
                quantize=args.quantize, fmi_version=args.fmi_version, steps=args.steps,
            )  # fmt: skip
        except RunAbortedError as aborted:  # keep what was recorded, then report
            folder = write_run(out, aborted.result, plots=not args.no_plots)  # type: ignore[arg-type]
            raise CanloopError(f"{aborted} (partial run in {folder})") from None
        except ValueError as error:  # bad gain/option/parameter names or values
            raise CanloopError(str(error)) from None
        folder = write_run(out, result, plots=not args.no_plots)
    print(metrics_text({args.law: result.metrics}), end="")
    print(f"run folder: {folder}")
    if not result.completed:
        print("canloop: run interrupted; partial results written", file=sys.stderr)
        return 130
    return 0
