"""``canloop laws``: the control laws with their gains and options (names, defaults, units,
choices) -- what ``--law``, ``--gain NAME=VALUE``, ``--option NAME=VALUE`` and ``--gains FILE``
accept. Installed plug-ins (entry-point group ``canloop.laws``) are listed too."""

from __future__ import annotations

import argparse
import json
import math

from canloop.laws import law_argument


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("laws", help="list the control laws, their gains and options",
                                   description=__doc__)
    parser.add_argument("law", nargs="?", type=law_argument, help="one law only")
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    parser.set_defaults(func=_main)


def _format(value: object) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _line(row: dict[str, object]) -> str:
    value = row["default"]
    unit = str(row["unit"] or "")
    text = f"    {row['name']:<22} {_format(value):<10} {unit:<9}"
    if unit == "rad" and isinstance(value, float):
        text += f" (= {math.degrees(value):g} deg)"
    if row["help"]:
        text += f"  {row['help']}"
    if row["choices"]:
        text += f"; one of {', '.join(row['choices'])}"  # type: ignore[arg-type]
    return text.rstrip()


def _main(args: argparse.Namespace) -> int:
    from canloop.laws import plugin_names, resolve_law
    from controllers.registry import LAWS, law_info, parameter_table

    names = [args.law] if args.law else list(LAWS)
    if not args.law:
        for name in plugin_names():  # installed plug-ins, even if not used yet
            resolve_law(name)
            if name not in names:
                names.append(name)
    if args.json:
        laws = []
        for law in names:
            info = law_info(law)
            laws.append({"law": law, "summary": info.summary, "plugin": info.plugin,
                         **parameter_table(law)})  # fmt: skip
        print(json.dumps({"laws": laws}, indent=2, default=str))
        return 0
    for law in names:
        info = law_info(law)
        origin = f" [plug-in {info.plugin}]" if info.plugin else ""
        print(f"{law}: {info.summary}{origin}")
        table = parameter_table(law)
        print("  gains (--gain NAME=VALUE, all > 0):")
        for row in table["gains"]:
            print(_line(row))
        print("  options (--option NAME=VALUE):")
        for row in table["options"]:
            print(_line(row))
    return 0
