"""``canloop run``: the main job -- the closed loop over CAN, with a bus log and a report.

By default plant and controller share one process on the in-process ``virtual`` bus; with
``--interface socketcan --channel vcan0`` (or any non-virtual bus) the controller runs as a
separate ``canloop controller`` process. Writes the same run folder as ``canloop sim`` plus the
bus log and ``bench.json`` (rejections, watchdogs, timing).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from canloop.commands.sim import add_run_arguments, overrides
from canloop.laws import LAW_HELP, law_argument
from core.errors import CanloopError
from core.interrupts import deferred_interrupts


def add_bench_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--law", type=law_argument, default="lyapunov", help=LAW_HELP)
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    parser.add_argument("--interface", help="python-can interface (default: config or virtual)")
    parser.add_argument("--channel", help="channel, e.g. vcan0 (default: config or private)")
    parser.add_argument("--rate", type=float, help="real time: samples per second (default 1/Ts)")
    parser.add_argument("--timeout", type=float, default=1.0,
                        help="lockstep: seconds to wait for the controller's answer")
    parser.add_argument("--log", type=Path, help="bus log (.log candump [default], .blf, .asc)")
    parser.add_argument("-o", "--out", type=Path, help="run folder (default runs/<stamp>-...)")


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("run", help="the closed loop over CAN (main job)",
                                   description=__doc__)
    add_run_arguments(parser)
    add_bench_arguments(parser)
    parser.set_defaults(func=_main, spawn_controller=True)


def run_bench_command(args: argparse.Namespace) -> int:
    """Shared by ``run`` and ``plant`` (which waits for an external controller)."""
    from canloop.bench import BenchOptions, BenchResult, run_bench
    from canloop.report import default_run_dir, reference_note, write_run
    from canloop.scenarios import load_scenario
    from canloop.sim import RunAbortedError
    from core.metrics import metrics_text
    from core.runlog import write_json

    gains, options, plant = overrides(args)
    if args.rate is not None and args.rate <= 0:
        raise CanloopError("--rate must be positive")
    if args.timeout <= 0:
        raise CanloopError("--timeout must be positive")
    scenario = load_scenario(args.scenario)
    note = reference_note(scenario)
    if note is not None:
        print(note, file=sys.stderr)
    folder = args.out or default_run_dir(scenario.name, args.law)
    bench = BenchOptions(
        mode=args.mode, interface=args.interface, channel=args.channel,
        log_path=args.log or folder / "bus.log", timeout=args.timeout,
        period=1.0 / args.rate if args.rate else None,
        separate_process=None if args.spawn_controller else True,
        spawn_controller=args.spawn_controller,
    )  # fmt: skip
    with deferred_interrupts():
        try:
            result = run_bench(scenario, args.law, bench, gains=gains, options=options,
                               plant_overrides=plant, fmi_version=args.fmi_version,
                               steps=args.steps)  # fmt: skip
        except RunAbortedError as aborted:  # keep what was recorded, then report
            partial: BenchResult = aborted.result  # type: ignore[assignment]
            write_run(folder, partial.run, plots=not args.no_plots)
            write_json(folder / "bench.json", partial.summary())
            raise CanloopError(f"{aborted} (partial run and bus log in {folder})") from None
        except ValueError as error:
            raise CanloopError(str(error)) from None
        write_run(folder, result.run, plots=not args.no_plots)
        write_json(folder / "bench.json", result.summary())
    print(metrics_text({args.law: result.run.metrics}), end="")
    _print_summary(result.summary())
    print(f"run folder: {folder}")
    if not result.run.completed:
        print("canloop: run interrupted; partial results and the bus log were written",
              file=sys.stderr)
        return 130
    return 0


def _print_summary(summary: dict[str, object]) -> None:
    rejected = {k: v for k, v in summary["plant_rejections"].items() if v}  # type: ignore[union-attr]
    print(f"bus: {summary['interface']} {summary['channel']}, {summary['frames_logged']} frames "
          f"logged to {summary['bus_log']}")
    print(f"samples {summary['samples']}, missed commands {summary['missed_commands']}, "
          f"rejected frames at the plant {rejected or 0}")
    if summary["plant_safe_stop_at"] is not None:
        print(f"PLANT SAFE STOP at t = {summary['plant_safe_stop_at']:.1f} s: "
              f"{summary['plant_safe_stop_reason']}")
    timing = summary["timing"]
    if timing:
        print("timing: " + ", ".join(f"{k} {v:.3f}" for k, v in timing.items()))  # type: ignore[union-attr]


def _main(args: argparse.Namespace) -> int:
    return run_bench_command(args)
