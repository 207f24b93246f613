"""SIGINT/SIGTERM handling that never loses data.

``deferred_interrupts()``: within the block the first SIGINT or SIGTERM only sets a flag; the
loops call ``check_interrupt()`` at safe points (between samples), which raises
KeyboardInterrupt there, so a signal can never land between receiving a frame and logging it.
Every ``finally``/context manager that flushes and closes logs then runs as on any error.
Inside an ``interruptible()`` block (the sample loops and the waits in them) a second signal
raises at once, for a loop stuck in a long wait; everywhere else -- setting up, and above all
writing the results after the loop -- any number of further signals are only counted.

``shielded()``: the writing of results (run folder, log tails, controller shutdown). Any number
of signals within it are only counted, never raised, so an impatient second or tenth Ctrl-C
cannot cut a file in half; ``signals_received()`` tells how many arrived.

``terminate_as_interrupt()``: SIGTERM raises KeyboardInterrupt immediately, like SIGINT does;
for commands with nothing to lose mid-way (offline replay).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

_requested = threading.Event()
_signum: list[int] = []
_shield_depth = [0]
_deferred_depth = [0]
_interruptible_depth = [0]


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def _defer(signum: int, frame: FrameType | None) -> None:
    if _requested.is_set() and _interruptible_depth[0] > 0 and _shield_depth[0] == 0:
        raise KeyboardInterrupt(f"signal {signum} (second)")
    _signum.append(signum)
    _requested.set()


def signals_received() -> int:
    """SIGINT/SIGTERM taken since the enclosing ``deferred_interrupts()`` began."""
    return len(_signum)


def check_interrupt() -> None:
    """Raise KeyboardInterrupt if a signal arrived inside ``deferred_interrupts()``."""
    if _requested.is_set():
        raise KeyboardInterrupt(f"signal {_signum[-1] if _signum else '?'}")


def interrupt_requested() -> bool:
    return _requested.is_set()


@contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Within the block, SIGINT/SIGTERM set a flag that ``check_interrupt`` turns into
    KeyboardInterrupt at the next safe point (main thread only)."""
    _requested.clear()
    _signum.clear()
    previous = {sig: signal.signal(sig, _defer) for sig in (signal.SIGINT, signal.SIGTERM)}
    _deferred_depth[0] += 1
    try:
        yield
    finally:
        _deferred_depth[0] -= 1
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        _requested.clear()


@contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises KeyboardInterrupt in the main thread."""
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextmanager
def interruptible() -> Iterator[None]:
    """Within the block (a sample loop) a second signal raises KeyboardInterrupt at once."""
    _interruptible_depth[0] += 1
    try:
        yield
    finally:
        _interruptible_depth[0] -= 1


@contextmanager
def shielded() -> Iterator[None]:
    """Within the block no SIGINT/SIGTERM raises: each is recorded (``interrupt_requested``)
    and the block runs to its end. Outside ``deferred_interrupts()`` a recorded signal raises
    KeyboardInterrupt once the block has ended. Main thread only; elsewhere a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    outermost = _deferred_depth[0] == 0 and _shield_depth[0] == 0
    if outermost:
        _requested.clear()
        _signum.clear()
    previous = {sig: signal.signal(sig, _defer) for sig in (signal.SIGINT, signal.SIGTERM)}
    _shield_depth[0] += 1
    try:
        yield
    finally:
        _shield_depth[0] -= 1
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if outermost and _requested.is_set():
        _requested.clear()
        last = _signum[-1] if _signum else "?"
        raise KeyboardInterrupt(f"signal {last} (after a shielded block)")
