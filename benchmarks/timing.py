"""The one timer of the benchmarks: median wall time over repeats (the machine is noisy).

Benchmarks run as scripts (``python benchmarks/bench_x.py``), so this directory is on
``sys.path`` and they import it as ``timing``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def median_seconds(action: Callable[[], object], repeats: int) -> float:
    """Median over ``repeats`` of the wall time of one ``action()`` call, in seconds."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        action()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)
