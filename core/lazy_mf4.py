"""Defer python-can's MF4 support until an ``.mf4`` file is opened.

``import can`` imports ``can.io.mf4`` eagerly, and that imports ``asammdf`` -- which brings
pandas, pyarrow, sympy and canmatrix: seconds on every process start, tens of seconds in a
User-Mode Linux guest (``benchmarks/bench_startup.py``, docs/bench.md), paid by every
``canloop controller`` and ``canloop plant`` even when no MF4 file is ever touched.

`install()` puts a finder first on ``sys.meta_path`` that answers ``can.io.mf4`` with a module
of two stand-ins: ``MF4Reader`` and ``MF4Writer`` subclass python-can's binary reader/writer
bases (so ``can.LogReader``/``can.Logger`` pick them by suffix as before), and constructing
one loads the real ``can.io.mf4`` (and asammdf) once and returns the real reader or writer.
The one difference a caller can see: the object is an instance of the real class, not of
``can.MF4Writer``. Call it before ``can`` (or ``cantools``, which imports ``can``) is first
imported; later calls, or a ``can`` already imported, leave everything as it is.
"""

from __future__ import annotations

import functools
import importlib.abc
import importlib.machinery
import importlib.util
import sys
from collections.abc import Sequence
from importlib.machinery import ModuleSpec
from types import ModuleType
from typing import Any

MODULE = "can.io.mf4"


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, name: str, path: Sequence[str] | None,
                  target: ModuleType | None = None) -> ModuleSpec | None:  # fmt: skip
        if name != MODULE:
            return None
        real = importlib.machinery.PathFinder.find_spec(name, path)
        if real is None or real.loader is None:
            return None
        return importlib.util.spec_from_loader(name, _StandInLoader(real))


class _StandInLoader(importlib.abc.Loader):
    """Builds the stand-in module; keeps the real module's spec for the first use."""

    def __init__(self, real: ModuleSpec) -> None:
        self.real = real

    def create_module(self, spec: ModuleSpec) -> None:
        return None  # the default module object

    def exec_module(self, module: ModuleType) -> None:
        from can.io.generic import BinaryIOMessageReader, BinaryIOMessageWriter

        load = functools.cache(lambda: _execute(self.real))

        class MF4Reader(BinaryIOMessageReader):
            """Stand-in: constructs python-can's real ``MF4Reader`` (loading asammdf)."""

            def __new__(cls, *args: Any, **kwargs: Any) -> Any:
                return load().MF4Reader(*args, **kwargs)

        class MF4Writer(BinaryIOMessageWriter):
            """Stand-in: constructs python-can's real ``MF4Writer`` (loading asammdf)."""

            def __new__(cls, *args: Any, **kwargs: Any) -> Any:
                return load().MF4Writer(*args, **kwargs)

        for stand_in in (MF4Reader, MF4Writer):
            stand_in.__module__ = MODULE
        module.MF4Reader, module.MF4Writer = MF4Reader, MF4Writer


def _execute(spec: ModuleSpec) -> ModuleType:
    """The real ``can.io.mf4``, run once outside ``sys.modules`` (the stand-in stays there)."""
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


def install() -> None:
    """Defer ``can.io.mf4`` (see the module docstring); idempotent."""
    if MODULE in sys.modules or any(isinstance(f, _Finder) for f in sys.meta_path):
        return
    sys.meta_path.insert(0, _Finder())
