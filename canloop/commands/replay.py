"""``canloop replay LOG``: regression-test a controller against a recorded CAN bus log.

Feeds the recorded plant side (pose, reference, bench frames) into a fresh controller -- in
this process as fast as possible, or with ``--onto IFACE:CHANNEL`` onto a live bus where a
``canloop controller`` process answers -- and compares every answer with the recorded one:
bit-exact by default, physical values with ``--tolerance``. The controller comes from the
run.json beside the log (law, gains, options, wheelbase, Ts); ``--law``/``--gain``/``--option``
override it (a what-if study: a table of command-metric deltas is printed).

Exit: 0 all match, 1 a divergence (the first one is printed), 2 the log cannot be trusted
(corrupt, truncated, E2E failures, missing frames or commands, another DBC) or a usage error.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from canloop.laws import law_argument
from canloop.options import numeric, parse_assignments
from core.errors import CanloopError
from core.interrupts import terminate_as_interrupt

RUN_JSON = "run.json"


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("replay", help="replay a CAN log into a controller and compare",
                                   description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("log", type=Path, help="bus log (.log candump, .blf, .asc, ...)")
    parser.add_argument("--run-json", type=Path,
                        help="the recording's run.json (default: run.json beside the log)")
    parser.add_argument("--law", type=law_argument,
                        help="controller law (default: the recording's)")
    parser.add_argument("--gains", type=Path, metavar="FILE", help="gains TOML (canloop tune)")
    parser.add_argument("--gain", action="append", metavar="NAME=VALUE", help="gain override")
    parser.add_argument("--option", action="append", metavar="NAME=VALUE",
                        help="controller option override")
    parser.add_argument("--wheelbase", type=float, help="l [m] (default: the recording's)")
    parser.add_argument("--ts", type=float,
                        help="sample period [s] (default: run.json, else BenchControl)")
    parser.add_argument("--tolerance", action="append", nargs="?", const="",
                        metavar="SIGNAL=VALUE",
                        help="compare physical values; alone: every signal within its DBC "
                             "resolution; SIGNAL=VALUE sets one (repeatable)")
    parser.add_argument("--report", type=Path, help="full diff (.md or .json) + PNG beside it")
    parser.add_argument("--onto", metavar="IFACE:CHANNEL",
                        help="timed replay onto a live bus, e.g. socketcan:vcan0")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="--onto: play this many times faster than recorded")
    parser.add_argument("--allow", action="append", default=[], metavar="REASON",
                        help="a defect reason that does not fail the replay (repeatable)")
    parser.set_defaults(func=_main)  # fmt: skip


def _load_run_json(args: argparse.Namespace) -> tuple[dict, Path | None]:
    path = args.run_json if args.run_json is not None else args.log.parent / RUN_JSON
    if not path.is_file():
        if args.run_json is not None:
            raise CanloopError(f"{path}: no such run.json")
        return {}, None
    try:
        run = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise CanloopError(f"{path}: not a readable run.json ({error})") from None
    if not isinstance(run, dict):
        raise CanloopError(f"{path}: not a run.json (expected an object)")
    return run, path


def _table(run: dict, key: str, path: Path | None) -> dict:
    """run[key] as a dict ({} if absent); CanloopError if it is something else."""
    value = run.get(key) or {}
    if not isinstance(value, dict):
        raise CanloopError(f"{path}: {key} must be an object, got {value!r}")
    return value


def resolve_config(args: argparse.Namespace, bench_period: float | None) -> tuple[dict, bool]:
    """(controller config, what-if?) from run.json and the command line."""
    run, path = _load_run_json(args)
    recorded_law = run.get("law")
    law = args.law or recorded_law
    if law is None:
        raise CanloopError(f"{args.log}: no run.json beside the log; give --law")
    from canloop.laws import resolve_law

    resolve_law(law)  # a recorded plug-in law is registered (or named in the error)
    from canloop.sim import wheelbase_of

    recorded_wheelbase = wheelbase_of(run.get("plant_parameters") or {})
    same_law = law == recorded_law
    recorded_gains = _table(run, "gains", path)
    recorded_options = _table(run, "controller_options", path)
    gains = dict(recorded_gains) if same_law else {}
    options = dict(recorded_options) if same_law else {}
    from canloop.commands.sim import gains_file_overrides

    file_gains, file_options = gains_file_overrides(args, law)
    gains.update(file_gains)
    options.update(file_options)
    gains.update(numeric(parse_assignments(args.gain, "gain"), "gain"))
    options.update(parse_assignments(args.option, "option"))
    wheelbase = recorded_wheelbase if args.wheelbase is None else args.wheelbase
    ts = args.ts if args.ts is not None else run.get("ts", bench_period)
    if ts is None:
        raise CanloopError(f"{args.log}: no sample period in run.json or BenchControl; give --ts")
    for name, value in (("--ts", ts), ("--wheelbase", wheelbase)):
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise CanloopError(f"{name} must be a positive number, got {value!r}")
    what_if = path is not None and (
        not same_law
        or gains != recorded_gains
        or options != recorded_options
        or wheelbase != recorded_wheelbase
    )
    source = "what-if" if what_if else (f"from {path}" if path is not None else "command line")
    config = {"law": law, "gains": gains, "options": options, "wheelbase": wheelbase,
              "ts": float(ts), "source": source}  # fmt: skip
    return config, what_if


def _tolerances(items: list[str] | None) -> dict[str, float] | None:
    if items is None:
        return None
    return numeric(parse_assignments([i for i in items if i], "tolerance"), "tolerance")


def _bus_spec(text: str) -> tuple[str, str]:
    interface, sep, channel = text.partition(":")
    if not sep or not interface or not channel:
        raise CanloopError(f"--onto {text!r}: expected IFACE:CHANNEL, e.g. socketcan:vcan0")
    if interface == "virtual":
        raise CanloopError("--onto: the virtual interface is in-process only; use socketcan")
    return interface, channel


def _main(args: argparse.Namespace) -> int:
    from can_bridge.bus import open_bus, resolve_bus_config
    from can_bridge.codec import Codec
    from can_bridge.logs import read_log
    from can_bridge.sample_table import replayed_table, sample_table
    from canloop.replay.compare import compare_tables, resolve_tolerances
    from canloop.replay.driver import replay_offline, replay_onto
    from canloop.replay.report import (
        DEFAULT_ALLOWED,
        ReplayResult,
        summary_lines,
        untrusted_message,
        write_report,
    )
    from controllers.registry import make_controller

    if not (math.isfinite(args.speed) and args.speed > 0):
        raise CanloopError("--speed must be a positive number")
    if args.report is not None and args.report.suffix.lower() not in (".md", ".json"):
        raise CanloopError(f"--report {args.report}: use a .md or .json file name")
    codec = Codec()
    try:
        tolerances = _tolerances(args.tolerance)
        if tolerances is not None:
            tolerances = resolve_tolerances(codec, tolerances)
    except ValueError as error:
        raise CanloopError(str(error)) from None
    log = read_log(args.log)
    recorded = sample_table(log.frames)
    target, controller_errors = "offline", []
    with terminate_as_interrupt():
        if args.onto is None:
            config, what_if = resolve_config(args, recorded.sample_period)
            try:
                controller = make_controller(config["law"], wheelbase=config["wheelbase"],
                                             gains=config["gains"], options=config["options"])
            except (ValueError, TypeError) as error:
                raise CanloopError(f"controller ({config['source']}): {error}") from None
            offline = replay_offline(log.frames, controller, config["ts"])
            replayed_frames, controller_errors = offline.frames, offline.controller_errors
        else:
            interface, channel = resolve_bus_config(*_bus_spec(args.onto))
            target, what_if = f"{interface}:{channel}", False
            ts = args.ts or recorded.sample_period or 0.1
            config = {"law": "live controller", "source": f"process on {target}", "ts": ts}
            player = open_bus(interface, channel)
            try:
                capture = open_bus(interface, channel)
                try:
                    replayed_frames = replay_onto(log.frames, player, capture, speed=args.speed)
                finally:
                    capture.shutdown()
            finally:
                player.shutdown()  # fmt: skip
    replayed = replayed_table(replayed_frames)
    result = ReplayResult(
        log=log, recorded=recorded, replayed=replayed,
        comparison=compare_tables(recorded, replayed, tolerances, codec),
        config=config, ts=float(config["ts"]), what_if=what_if, target=target,
        controller_errors=controller_errors,
    )  # fmt: skip
    allowed = DEFAULT_ALLOWED | set(args.allow)
    print("\n".join(summary_lines(result, allowed)))
    if args.report is not None:
        try:
            written = write_report(args.report, result, allowed)
        except OSError as error:
            raise CanloopError(f"cannot write report {args.report}: {error}") from None
        print("report: " + ", ".join(str(p) for p in written))
    code = result.exit_code(allowed)
    if code == 2:
        raise CanloopError(untrusted_message(result, allowed))
    return code
