"""Gains files: what ``canloop tune`` writes and ``--gains FILE`` reads (TOML).

    # canloop tune: lyapunov-scheduled on paper, circuit_r30 (cost 0.0123)
    law = "lyapunov-scheduled"      # optional: the law the file is for
    [gains]                         # numbers > 0, names of the law's gains
    k1 = 0.9
    [options]                       # optional: the law's options
    natural_frequency = 2.5

Unknown top-level keys, unknown gain or option names (for the law given) and gains that are
not positive finite numbers are one-line errors naming the file and the key.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from pathlib import Path

from core.errors import CanloopError

TOP_LEVEL = ("law", "gains", "options")


def read_gains_file(
    path: Path, law: str | None = None
) -> tuple[str | None, dict[str, float], dict[str, object]]:
    """(law named in the file or None, gains, options), checked against ``law`` (or the
    file's own law) when one is known."""
    from canloop.laws import resolve_law
    from controllers.registry import default_gains, default_options

    try:
        document = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CanloopError(f"gains file {path}: not found") from None
    except (OSError, UnicodeDecodeError) as error:
        raise CanloopError(f"gains file {path}: cannot read ({error})") from None
    except tomllib.TOMLDecodeError as error:
        raise CanloopError(f"gains file {path}: not valid TOML ({error})") from None
    unknown = [key for key in document if key not in TOP_LEVEL]
    if unknown:
        raise CanloopError(f"gains file {path}: unknown key {unknown[0]!r} "
                           f"(allowed: {', '.join(TOP_LEVEL)})")  # fmt: skip
    file_law = document.get("law")
    if file_law is not None and not isinstance(file_law, str):
        raise CanloopError(f"gains file {path}: law must be a string")
    if law is not None and file_law is not None and file_law != law:
        raise CanloopError(f"gains file {path} is for law {file_law!r}, not {law!r}")
    target = law or file_law
    gains_table = document.get("gains", {})
    options_table = document.get("options", {})
    for name, table in (("gains", gains_table), ("options", options_table)):
        if not isinstance(table, Mapping):
            raise CanloopError(f"gains file {path}: {name} must be a table")
    gains: dict[str, float] = {}
    for name, value in gains_table.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise CanloopError(f"gains file {path}: gains.{name} must be a number, got {value!r}")
        if not (math.isfinite(value) and value > 0):
            raise CanloopError(f"gains file {path}: gains.{name} must be > 0, got {value!r}")
        gains[name] = float(value)
    options = dict(options_table)
    if target is not None:
        resolve_law(target)
        for kind, values, valid in (("gain", gains, default_gains(target)),
                                    ("option", options, default_options(target))):  # fmt: skip
            for name in values:
                if name not in valid:
                    raise CanloopError(f"gains file {path}: unknown {kind} {name!r} for law "
                                       f"{target!r}; valid: {', '.join(valid)}")  # fmt: skip
    return file_law, gains, options


def _toml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(float(value)) if isinstance(value, float) else str(value)
    return '"' + str(value).replace("\\", "\\\\").replace('"', '\\"') + '"'


def gains_file_text(
    law: str, gains: Mapping[str, float], options: Mapping[str, object], comment: str = ""
) -> str:
    """The TOML text of a gains file (read back by :func:`read_gains_file` exactly)."""
    lines = [f"# {line}" for line in comment.splitlines()]
    lines += [f"law = {_toml_value(law)}", "", "[gains]"]
    lines += [f"{name} = {_toml_value(float(value))}" for name, value in gains.items()]
    if options:
        lines += ["", "[options]"]
        lines += [f"{name} = {_toml_value(value)}" for name, value in options.items()]
    return "\n".join(lines) + "\n"
