"""``canloop laws``: the control laws with their gains and options (names, defaults, choices)
-- what ``--gain NAME=VALUE`` and ``--option NAME=VALUE`` accept."""

from __future__ import annotations

import argparse
import math


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("laws", help="list the control laws, their gains and options",
                                   description=__doc__)
    parser.add_argument("law", nargs="?", choices=("lyapunov", "smc"), help="one law only")
    parser.set_defaults(func=_main)


def _format(value: object) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


#: Units of the gains and numeric options (eqs. 8, 11-13 and the controllers' docstrings).
UNITS = {
    "lyapunov": {"k1": "1/s", "k2": "1/m^2", "k3": "1/s"},
    "smc": {"k1": "1/s", "k2": "1/s", "k3": "m/s", "P1": "1/s", "Q1": "m/s^2", "P2": "1/s",
            "Q2": "m/s^2", "boundary_layer": "m/s", "denominator_min": "m/s", "cos_min": "-"},
    "*": {"steering_max": "rad", "guard_speed": "m/s", "speed_min": "m/s", "speed_max": "m/s"},
}


def unit_of(law: str, name: str) -> str:
    return UNITS.get(law, {}).get(name) or UNITS["*"].get(name, "")


def _main(args: argparse.Namespace) -> int:
    from controllers import lyapunov, sliding_mode
    from controllers.registry import LAWS, default_gains, default_options

    choices = {
        "lyapunov": {"error_frame": lyapunov.ERROR_FRAMES,
                     "steering_speed": lyapunov.STEERING_SPEEDS},
        "smc": {"derivation": sliding_mode.DERIVATIONS,
                "eq24_reading": sliding_mode.EQ24_READINGS,
                "switching": sliding_mode.SWITCHINGS,
                "steering_speed": sliding_mode.STEERING_SPEEDS},
    }  # fmt: skip
    for law in [args.law] if args.law else list(LAWS):
        doc = (LAWS[law].__doc__ or "").strip().splitlines()[0]
        print(f"{law}: {doc}")
        print("  gains (--gain NAME=VALUE, all > 0):")
        for name, value in default_gains(law).items():
            print(f"    {name:<16} {_format(value):<10} {unit_of(law, name)}")
        print("  options (--option NAME=VALUE):")
        for name, value in default_options(law).items():
            allowed = choices[law].get(name)
            extra = f"one of {', '.join(allowed)}" if allowed else unit_of(law, name)
            if name == "steering_max" and isinstance(value, float):
                extra = f"rad (= {math.degrees(value):g} deg)"
            print(f"    {name:<16} {_format(value):<10} {extra}")
    return 0
