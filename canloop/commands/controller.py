"""``canloop controller``: a controller process on a CAN bus.

Reads pose/reference frames, runs the law once per complete sample, writes command and
diagnostics frames; commands a safe stop when its inputs are stale (no sample for more than
--stale-after seconds, default 3 Ts). Prints ``ready`` once the bus is open; exits when the
plant announces the end of the run (BenchControl FINISHED/ABORTED), or on SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from canloop.laws import LAW_HELP, law_argument
from canloop.options import numeric, parse_assignments
from core.errors import CanloopError
from core.interrupts import deferred_interrupts


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("controller", help="controller process on a CAN bus",
                                   description=__doc__)
    parser.add_argument("--law", type=law_argument, default="lyapunov", help=LAW_HELP)
    parser.add_argument("--interface", help="python-can interface (default: config)")
    parser.add_argument("--channel", help="channel, e.g. vcan0")
    parser.add_argument("--ts", type=float, default=0.1, help="sample period Ts [s]")
    parser.add_argument("--wheelbase", type=float, default=1.794, help="l [m] for eq. 25")
    parser.add_argument("--gains", type=Path, metavar="FILE", help="gains TOML (canloop tune)")
    parser.add_argument("--gain", action="append", metavar="NAME=VALUE")
    parser.add_argument("--option", action="append", metavar="NAME=VALUE")
    parser.add_argument("--stale-after", type=float,
                        help="input watchdog [s] (default 3 Ts; `canloop run` sets it)")
    parser.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from can_bridge.bus import open_bus, resolve_bus_config
    from can_bridge.controller_node import ControllerNode
    from canloop.bench import serve
    from controllers.registry import make_controller

    if args.ts <= 0:
        raise CanloopError("--ts must be positive")
    from canloop.commands.sim import gains_file_overrides

    gains, options = gains_file_overrides(args, args.law)
    gains.update(numeric(parse_assignments(args.gain, "gain"), "gain"))
    options.update(parse_assignments(args.option, "option"))
    try:
        controller = make_controller(args.law, wheelbase=args.wheelbase, gains=gains,
                                     options=options)  # fmt: skip
    except ValueError as error:
        raise CanloopError(str(error)) from None
    interface, channel = resolve_bus_config(args.interface, args.channel)
    if interface == "virtual":
        raise CanloopError("the virtual interface is in-process only; use `canloop run`")
    bus = open_bus(interface, channel)
    if args.stale_after is not None and args.stale_after <= 0:
        raise CanloopError("--stale-after must be positive")
    node = ControllerNode(controller, bus.send, args.ts, stale_after=args.stale_after,
                          clock=time.monotonic)  # fmt: skip
    interrupted = False
    try:
        with deferred_interrupts():
            print("ready", flush=True)
            try:
                serve(bus, node)
            except KeyboardInterrupt:
                interrupted = True
    finally:
        bus.shutdown()
    report = {"samples": node.stats.samples, "watchdog_stops": node.stats.safe_stop_commands,
              "rejections": node.codec.rejections.as_dict(),
              "listener_errors": node.stats.listener_errors}  # fmt: skip
    print(json.dumps(report), flush=True)
    return 130 if interrupted else 0
