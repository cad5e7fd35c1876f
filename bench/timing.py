"""Shared timing of the core benchmarks: microseconds per call of ``fn(k)``, over repeated passes."""

import time


def per_call_us(fn, frames: int, repeats: int) -> list[float]:
    """Mean microseconds per call of ``fn(k)``, k = 0..frames-1, once per pass, for ``repeats`` passes."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for k in range(frames):
            fn(k)
        times.append((time.perf_counter() - start) / frames * 1e6)
    return times
