"""``canloop`` command line: dispatches to one module per subcommand in ``canloop.commands``."""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from canloop import __version__
from core.errors import CanloopError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="canloop",
        description="CAN-in-the-loop bench for path-following controllers against an FMI plant.",
    )
    parser.add_argument("--version", action="version", version=f"canloop {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    import canloop.commands as commands

    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"canloop.commands.{info.name}")
        module.add_subparser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)  # --law resolves plug-ins while parsing
        return int(args.func(args) or 0)
    except CanloopError as error:
        lines = str(error).strip().splitlines() or [type(error).__name__]
        print(f"canloop: error: {lines[0]}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("canloop: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
