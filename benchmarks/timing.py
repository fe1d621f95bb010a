"""Timing helper shared by the benchmarks."""

import time


def best_of(f, reps=5):
    """Shortest time per unit over ``reps`` calls of ``f`` (which returns its unit count), s."""
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        n = f()
        ts.append((time.perf_counter() - t0) / n)
    return min(ts)
