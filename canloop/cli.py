"""``canloop`` command line: dispatches to one module per subcommand in ``canloop.commands``."""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import signal
import sys

from canloop import __version__
from core.errors import CanloopError

_NO_HELP = "\x00"  # placeholder help of an option given none: only its default is shown


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Descriptions as written; every option with a default says it: ``(default: X)``."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = "" if action.help == _NO_HELP else (action.help or "")
        default = action.default
        if ("%(default)" in text or default in (None, False, argparse.SUPPRESS, [])
                or not action.option_strings or text == argparse.SUPPRESS):
            return text
        return f"{text} (default: %(default)s)".strip()


def _with_formatter(subparsers: argparse._SubParsersAction) -> None:
    """Give every subcommand parser (and theirs) the HelpFormatter unless it sets its own."""
    original = subparsers.add_parser

    def add_parser(name: str, **kwargs: object) -> argparse.ArgumentParser:
        if kwargs.get("formatter_class") in (None, argparse.RawDescriptionHelpFormatter,
                                             argparse.ArgumentDefaultsHelpFormatter):
            kwargs["formatter_class"] = HelpFormatter
        parser = original(name, **kwargs)
        nested = parser.add_subparsers
        add_argument = parser.add_argument

        def add_argument_with_help(*args: object, **kw: object) -> argparse.Action:
            if kw.get("help") is None and kw.get("default") not in (None, False):
                kw["help"] = _NO_HELP  # argparse prints nothing for an option without help
            return add_argument(*args, **kw)  # type: ignore[arg-type]

        parser.add_argument = add_argument_with_help  # type: ignore[method-assign]

        def add_subparsers(**kw: object) -> argparse._SubParsersAction:
            action = nested(**kw)
            _with_formatter(action)
            return action

        parser.add_subparsers = add_subparsers  # type: ignore[method-assign]
        return parser

    subparsers.add_parser = add_parser  # type: ignore[method-assign]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="canloop",
        description="CAN-in-the-loop bench for path-following controllers against an FMI plant.",
    )
    parser.add_argument("--version", action="version", version=f"canloop {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _with_formatter(subparsers)
    import canloop.commands as commands

    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"canloop.commands.{info.name}")
        module.add_subparser(subparsers)
    return parser


#: Exit code when stdout closes early (``canloop ... | head``): 128 + SIGPIPE, as a shell
#: reports a process that a closed pipe stopped.
BROKEN_PIPE_EXIT = 141


def _silence_stdout() -> None:
    """After EPIPE: point stdout at /dev/null so the interpreter's final flush cannot fail."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def main(argv: list[str] | None = None) -> int:
    from canloop import provenance

    parser = build_parser()
    provenance.set_command(list(sys.argv[1:] if argv is None else argv))
    try:
        try:
            args = parser.parse_args(argv)  # --law resolves plug-ins while parsing
            code = int(args.func(args) or 0)
            sys.stdout.flush()
        except BrokenPipeError:
            _silence_stdout()
            code = BROKEN_PIPE_EXIT
        except CanloopError as error:
            lines = str(error).strip().splitlines() or [type(error).__name__]
            print(f"canloop: error: {lines[0]}", file=sys.stderr)
            code = 2
        except KeyboardInterrupt:
            print("canloop: interrupted", file=sys.stderr)
            code = 130
    except KeyboardInterrupt:  # a further signal while the outcome was being reported
        code = 130
    except BrokenPipeError:
        _silence_stdout()
        code = BROKEN_PIPE_EXIT
    return code


def run() -> None:
    """The ``canloop`` executable: :func:`main`, then exit. Once the command has ended, further
    SIGINT/SIGTERM are ignored, so a late Ctrl-C cannot turn the shutdown into a traceback."""
    try:
        code = main()
    except KeyboardInterrupt:
        code = 130
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    sys.exit(code)


if __name__ == "__main__":
    run()
