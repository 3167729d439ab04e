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


def paired_seconds(first: Callable[[], object], second: Callable[[], object], repeats: int) -> tuple[float, float, float]:
    """(median seconds of ``first``, of ``second``, median of the per-pair ratios second / first) over
    ``repeats`` pairs, the two run back to back in each pair so that a change in the machine's load
    reaches both alike."""
    pairs = [(seconds(first), seconds(second)) for _ in range(repeats)]
    return (statistics.median(a for a, _ in pairs), statistics.median(b for _, b in pairs),
            statistics.median(b / a for a, b in pairs))
