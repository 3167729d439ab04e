"""Median wall time of a callable over several runs, for the benchmarks."""
from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def seconds(fn: Callable[[], object]) -> float:
    """Wall seconds of one call of ``fn``."""
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def median_seconds(fn: Callable[[], object], repeats: int, warm_up: bool = True) -> float:
    """Median seconds of ``repeats`` calls of ``fn``, after one untimed call unless ``warm_up`` is False."""
    if warm_up:
        fn()
    return statistics.median(seconds(fn) for _ in range(repeats))

