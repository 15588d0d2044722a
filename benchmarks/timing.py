"""Timing helper shared by the benchmark scripts (not a test, not part of the package)."""

import statistics
import time

__all__ = ["per_call"]


def per_call(fn, calls, repeats):
    """Median seconds per call over ``repeats`` batches of ``calls`` calls, after a warm-up
    call (which also triggers any compilation)."""
    fn()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter() - t0) / calls)
    return statistics.median(samples)
