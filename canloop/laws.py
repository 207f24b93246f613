"""Which control law a name means: a bundled law, an entry point of the group
``canloop.laws``, or ``package.module:Class`` (plug-ins, docs/controllers.md).

A plug-in class follows core.controller.Controller, is constructed as
``cls(wheelbase, gains, options)`` and names its parameter dataclasses ``Gains`` and
``Options`` (class attributes; a missing one means "no parameters"). It is registered under
the name it was given by (the entry point's name, or the ``module:Class`` text), so that name
is what ``--law``, run.json, the controller process and replay carry.
"""

from __future__ import annotations

import dataclasses
import importlib
from importlib import metadata

from controllers.registry import LawInfo, law_info, register_law
from core.errors import CanloopError

ENTRY_POINT_GROUP = "canloop.laws"
LAW_HELP = "control law: a name from `canloop laws`, an installed plug-in or package.module:Class"


@dataclasses.dataclass(frozen=True)
class _NoParameters:
    """A plug-in without gains or options."""


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def plugin_names() -> list[str]:
    """Names of the installed entry points of the group ``canloop.laws``."""
    return sorted(_entry_points())


def _register_class(name: str, cls: object, origin: str) -> LawInfo:
    if not isinstance(cls, type):
        raise CanloopError(f"law {name!r}: {origin} is not a class")
    if not callable(getattr(cls, "step", None)) or not callable(getattr(cls, "reset", None)):
        raise CanloopError(f"law {name!r}: {origin} has no step()/reset() (see "
                           "docs/controllers.md)")  # fmt: skip
    gains_type = getattr(cls, "Gains", _NoParameters)
    options_type = getattr(cls, "Options", _NoParameters)
    for kind, item in (("Gains", gains_type), ("Options", options_type)):
        if not dataclasses.is_dataclass(item):
            raise CanloopError(f"law {name!r}: {origin}.{kind} is not a dataclass")
    try:
        return register_law(LawInfo(name, cls, gains_type, options_type, plugin=origin,
                                    sliding_surfaces=bool(getattr(cls, "sliding_surfaces",
                                                                  False))))  # fmt: skip
    except ValueError as error:
        raise CanloopError(str(error)) from None


def _import_path(name: str) -> LawInfo:
    module_name, _, attribute = name.partition(":")
    if not module_name or not attribute:
        raise CanloopError(f"law {name!r}: a plug-in path is package.module:Class")
    try:
        module = importlib.import_module(module_name)
    except Exception as error:  # the plug-in's own import errors included
        raise CanloopError(f"law {name!r}: cannot import module {module_name!r} "
                           f"({type(error).__name__}: {error})") from None  # fmt: skip
    target: object = module
    for part in attribute.split("."):
        if not hasattr(target, part):
            raise CanloopError(f"law {name!r}: module {module_name!r} has no {attribute!r}")
        target = getattr(target, part)
    return _register_class(name, target, name)


def resolve_law(name: str) -> LawInfo:
    """The law ``name`` (registering a plug-in on first use); CanloopError naming what was
    tried when there is none."""
    try:
        return law_info(name)
    except ValueError:
        pass
    if ":" in name:
        return _import_path(name)
    entry_points = _entry_points()
    if name in entry_points:
        entry = entry_points[name]
        try:
            cls = entry.load()
        except Exception as error:
            raise CanloopError(f"law {name!r}: entry point {entry.value!r} of group "
                               f"{ENTRY_POINT_GROUP!r} failed to load "
                               f"({type(error).__name__}: {error})") from None  # fmt: skip
        return _register_class(name, cls, entry.value)
    from controllers.registry import BUNDLED_LAWS

    installed = ", ".join(sorted(entry_points)) or "none installed"
    raise CanloopError(
        f"unknown law {name!r}: not a bundled law ({', '.join(BUNDLED_LAWS)}), not an entry "
        f"point of group {ENTRY_POINT_GROUP!r} ({installed}), and not a package.module:Class path"
    )


def law_argument(text: str) -> str:
    """argparse ``type=`` for ``--law``: the name, once it resolves (else a one-line error)."""
    resolve_law(text)
    return text
