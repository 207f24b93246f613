"""``canloop sim``: the closed loop without CAN (plant FMU + reference + controller, lockstep)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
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
    add_output_arguments(parser)


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    """``--json`` and ``--quiet``, for every command that prints results."""
    parser.add_argument("--json", action="store_true",
                        help="print the results as one JSON document on stdout")
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="no progress bars and no tables (errors and --json still print)")


def emit(args: argparse.Namespace, payload: dict, text: Callable[[], None]) -> None:
    """Print ``payload`` as JSON (--json), else the human text (nothing with --quiet)."""
    if getattr(args, "json", False):
        print(json.dumps(json_safe(payload), indent=2))
    elif not getattr(args, "quiet", False):
        text()


def json_safe(value: object) -> object:
    """NaN/inf -> null, tuples -> lists, paths -> strings: strict JSON for other tools."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


def show_progress(args: argparse.Namespace) -> bool:
    from canloop.progress import enabled

    return enabled(getattr(args, "quiet", False))


def overrides(args: argparse.Namespace) -> tuple[dict, dict, dict]:
    gains, options = gains_file_overrides(args, getattr(args, "law", None))
    gains.update(numeric(parse_assignments(args.gain, "gain"), "gain"))
    options.update(parse_assignments(args.option, "option"))
    from canloop.scenarios import check_overrides

    plant = check_overrides(parse_assignments(args.plant_set, "plant parameter"))
    if args.seed is not None:
        plant.update(check_overrides({"seed": args.seed}, what="--seed"))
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
    from canloop.progress import sample_bar
    from canloop.report import default_run_dir, reference_note, write_run
    from canloop.scenarios import load_scenario
    from canloop.sim import RunAbortedError, run_closed_loop, sample_count
    from core.runlog import prepare_run_folder

    gains, options, plant = overrides(args)
    scenario = load_scenario(args.scenario)
    note = reference_note(scenario)
    if note is not None:
        print(note, file=sys.stderr)
    total = sample_count(scenario, args.steps)
    out = prepare_run_folder(args.out) if args.out else default_run_dir(scenario.name, args.law)
    with deferred_interrupts():
        try:
            with sample_bar(total, f"sim {args.law}", show_progress(args)) as on_sample:
                result = run_closed_loop(
                    scenario, args.law, gains=gains, options=options, plant_overrides=plant,
                    quantize=args.quantize, fmi_version=args.fmi_version, steps=args.steps,
                    on_sample=on_sample,
                )  # fmt: skip
        except RunAbortedError as aborted:  # keep what was recorded, then report
            folder = write_run(out, aborted.result, plots=not args.no_plots)  # type: ignore[arg-type]
            raise CanloopError(f"{aborted} (partial run in {folder})") from None
        except ValueError as error:  # bad gain/option/parameter names or values
            raise CanloopError(str(error)) from None
        announce_partial(result.completed)
        folder = write_run(out, result, plots=not args.no_plots)
    kind = "CAN-quantized sim" if args.quantize else "unquantized sim (no CAN resolutions)"

    def text() -> None:
        print(f"{scenario.name}, {args.law}: {kind}")
        print(metrics_text({args.law: result.metrics}), end="")
        print(f"run folder: {folder}")

    emit(args, {"command": "sim", "scenario": scenario.name, "law": args.law,
                "quantized": args.quantize, "completed": result.completed,
                "samples": result.metrics.samples, "metrics": result.metrics.as_dict(),
                "run_folder": folder}, text)  # fmt: skip
    if not result.completed:
        print("canloop: run interrupted; partial results written", file=sys.stderr)
        return 130
    return 0


def announce_partial(completed: bool) -> None:
    """After an interrupt: say that the partial run is being written and cannot be cut."""
    if not completed:
        print("canloop: interrupted; writing the partial run folder (further Ctrl-C are "
              "ignored until it is complete)", file=sys.stderr, flush=True)
