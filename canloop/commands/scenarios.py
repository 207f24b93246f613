"""``canloop scenarios``: the bundled scenarios (``scenarios/*.toml``) with their period,
length, speed limit and description -- what ``--scenario NAME`` accepts."""

from __future__ import annotations

import argparse
import json


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("scenarios", help="list the bundled scenarios",
                                   description=__doc__)
    parser.add_argument("--json", action="store_true", help="print them as one JSON document")
    parser.set_defaults(func=_main)


def _describe(name: str) -> dict[str, object]:
    from canloop.scenarios import load_scenario
    from core.errors import CanloopError

    scenario = load_scenario(name)
    entry: dict[str, object] = {"name": name, "description": scenario.description,
                                "ts": scenario.ts, "max_speed": scenario.limits.max_speed,
                                "file": str(scenario.source)}  # fmt: skip
    try:
        reference = scenario.build_reference()
    except CanloopError as error:  # e.g. a reference file that is not on this machine
        entry.update(samples=None, duration=None, unavailable=str(error).splitlines()[0])
        return entry
    duration = reference.duration if scenario.duration is None else scenario.duration
    entry.update(samples=round(duration / scenario.ts) + (scenario.duration is None),
                 duration=duration)  # fmt: skip
    return entry


def _main(args: argparse.Namespace) -> int:
    from core.scenario import list_scenarios

    entries = [_describe(name) for name in list_scenarios()]
    if args.json:
        print(json.dumps({"scenarios": entries}, indent=2))
        return 0
    print(f"{'scenario':<20}{'Ts [s]':>7}{'length [s]':>12}{'v max [m/s]':>13}  description")
    for e in entries:
        length = "n/a" if e["duration"] is None else f"{e['duration']:.1f}"
        print(f"{e['name']:<20}{e['ts']:>7g}{length:>12}{e['max_speed']:>13g}  "
              f"{e['description'] or ''}")
        if e.get("unavailable"):
            print(f"{'':<20}  not runnable here: {e['unavailable']}")
    return 0
