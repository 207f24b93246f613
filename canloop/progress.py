"""Progress bars for the long commands (tqdm, on stderr): shown only when stdout is a
terminal and ``--quiet`` is not given, so logs, pipes and CI output stay clean."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import IO

#: Update the bar every this many samples (tqdm is cheap, but the lockstep loop is hot).
EVERY = 25


def enabled(quiet: bool = False, stream: IO[str] | None = None) -> bool:
    """Bars are for people at a terminal: stdout a TTY and not --quiet."""
    stream = sys.stdout if stream is None else stream
    try:
        return not quiet and stream.isatty()
    except (AttributeError, ValueError):
        return False


@contextmanager
def sample_bar(total: int, desc: str, show: bool, unit: str = "sample"
               ) -> Iterator[Callable[[int], None] | None]:  # fmt: skip
    """A callback ``on_sample(k)`` that advances a bar of ``total`` samples (None when not
    shown, so the loops pay nothing)."""
    if not show:
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True,
               leave=False, mininterval=0.2)  # fmt: skip
    done = [0]

    def on_sample(k: int) -> None:
        if (k + 1) % EVERY == 0 or k + 1 == total:
            bar.update(k + 1 - done[0])
            done[0] = k + 1

    try:
        yield on_sample
    finally:
        bar.close()


def items(sequence: list, desc: str, show: bool) -> Iterator:
    """Iterate ``sequence`` with a bar (logs of a replay suite, laws of a compare)."""
    if not show:
        yield from sequence
        return
    from tqdm import tqdm

    yield from tqdm(sequence, desc=desc, file=sys.stderr, leave=False, dynamic_ncols=True)
