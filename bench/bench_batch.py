"""Benchmark of runs trained together in one process (exp_batch.BatchLoop) beside the one-run trainer and the
plain NumPy reference, all measured in this run.

Each run: 3 boats in the TEACH phase (three Q updates and two selections per frame), its partition from a real
recording round, as in bench_pipeline. K runs take the paper grid's (m, seed) in turn (m in {10, 20, 50, 100,
200, 500} x seeds 0, 1, K = 12 is the grid of one discretiser), in the paper's steady wind; at K = 12 also in winds
that shift and gust from each run's seed (alike only in runs of one seed). For each K: boat-steps/s of the batch
(one process, one core), the same K runs' frames stepped one run at a time by today's one-run loop
(``FrameLoop.run``), the ratios, and the share of the boats the batch observed (boats alike in all their world is,
bit for bit, are observed once: exp_batch.alike_rows). The reference is bench_pipeline's per-boat NumPy pipeline
at m = 500 (its figure per boat-step does not depend much on m). Memory per run: the process's resident memory
grown by building the runs, per run. The paper grid's wall time on the machine's cores follows from the rate of
K = 12 / cores runs per process.

Times are the process's CPU time (per core, and less disturbed by other work on a shared machine than wall
time; the reference is timed the same way). Target: >= 150,000 boat-steps/s per core at K = 12. Exits 1 when
the target is missed. Best of ``--repeats`` alternated repeats (the best is the least disturbed).

Run: NUMBA_CACHE_DIR=build/numba_cache .venv/bin/python bench/bench_batch.py [--frames 5000]
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import sys
import time

os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(__file__), "..", "build", "numba_cache"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_pipeline import BOATS, NumpyReferencePipeline, pipeline  # noqa: E402
from sail_bringup.exp_batch import BatchLoop  # noqa: E402
from sail_bringup.exp_config import PAPER_GRID_M, PAPER_GRID_SEEDS, PAPER_STEPS  # noqa: E402

TARGET_BOAT_STEPS_PER_S = 150_000
GRID_RUNS = len(PAPER_GRID_M) * len(PAPER_GRID_SEEDS)


def resident_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def grid_runs(k: int) -> list[tuple[int, int]]:
    """The (m, seed) of K runs: every (GRID_RUNS / K)-th run of the paper grid in its order (largest m first), as
    sail-experiment deals the grid out to processes of K runs (K = 1: m = 500, as bench_pipeline)."""
    runs = sorted([(m, seed) for m in PAPER_GRID_M for seed in PAPER_GRID_SEEDS], key=lambda r: (-r[0], r[1]))
    step = max(1, len(runs) // k)
    return [runs[(i * step) % len(runs)] for i in range(k)]


def best_us_per_frame(step, frames: int, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        start = time.process_time()
        step(frames)
        best = min(best, (time.process_time() - start) / frames * 1e6)
    return best


def measure(k: int, frames: int, repeats: int, wind_varies: bool = False) -> dict:
    """Microseconds per frame of K runs as one batch, and of the same runs one after the other alone; the share of
    the boats the batch observed (one of each kind of boat alike, exp_batch.alike_rows)."""
    before = resident_bytes()
    loops = [pipeline(m, seed=seed, wind_varies=wind_varies) for m, seed in grid_runs(k)]
    alone_loops = [pipeline(m, seed=seed, wind_varies=wind_varies) for m, seed in grid_runs(k)]  # the one-run loop's
    per_run_bytes = (resident_bytes() - before) / (2 * k)
    batch = BatchLoop(loops)
    batch.run(200)  # warm: the batch kernels compiled or loaded
    batch.observed = 0
    us_batch = us_alone = math.inf
    for _ in range(repeats):  # alternated, so that a disturbed stretch of time hits both alike
        us_batch = min(us_batch, best_us_per_frame(batch.run, frames, 1))
        us_alone = min(us_alone, sum(best_us_per_frame(loop.run, max(1, frames // k), 1) for loop in alone_loops))
    observed = batch.observed / (repeats * frames * batch.state.shape[0])
    return {"k": k, "us_batch": us_batch, "us_alone": us_alone, "bytes_per_run": per_run_bytes, "observed": observed}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=5_000, help="frames of each timed batch run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--reference-frames", type=int, default=500)
    parser.add_argument("--k", default="1,3,6,12", help="comma-separated batch sizes")
    args = parser.parse_args(argv)
    n = len(BOATS)
    ks = [int(v) for v in args.k.split(",")]
    reference_loop = pipeline(500)
    ref = NumpyReferencePipeline(reference_loop.agent.discretiser.generators, reference_loop.config)
    ref.frame()
    started = time.process_time()
    for _ in range(args.reference_frames):
        ref.frame()
    us_ref = (time.process_time() - started) / args.reference_frames * 1e6
    rate_ref = n / us_ref * 1e6
    print(f"{n} boats per run, TEACH phase; plain NumPy reference (m = 500) {rate_ref:,.0f} boat-steps/s")
    print("   K  wind     m of the runs          batch boat-steps/s   one-run loop   batch / one-run"
          "   batch / reference   boats observed   memory per run")
    rates = {}
    for k, varies in [(k, False) for k in ks] + [(GRID_RUNS, True)] * (GRID_RUNS in ks):
        r = measure(k, args.frames, args.repeats, varies)
        rate, rate_alone = k * n / r["us_batch"] * 1e6, k * n / r["us_alone"] * 1e6
        rates[k, varies] = rate
        ms = ",".join(str(m) for m in sorted({m for m, _ in grid_runs(k)}))
        print(f"  {k:2d}  {'varies' if varies else 'steady'}   {ms:21s} {rate:16,.0f} {rate_alone:14,.0f} "
              f"{rate / rate_alone:13.2f} x {rate / rate_ref:16.1f} x {r['observed']:14.0%} "
              f"{max(0.0, r['bytes_per_run']) / 2**20:12.1f} MiB")
    cores = os.cpu_count() or 1
    if GRID_RUNS in ks or GRID_RUNS // cores in ks:
        per_process = GRID_RUNS // cores if GRID_RUNS // cores in ks else GRID_RUNS
        seconds = GRID_RUNS * PAPER_STEPS * n / (min(cores, GRID_RUNS // per_process) * rates[per_process, False])
        print(f"paper grid, {GRID_RUNS} runs of {PAPER_STEPS:,} frames on {cores} cores ({per_process} runs per "
              f"process, TEACH-phase rate): {seconds / 60:.1f} min")
    ok = GRID_RUNS not in ks or rates[GRID_RUNS, False] >= TARGET_BOAT_STEPS_PER_S
    print(f"target >= {TARGET_BOAT_STEPS_PER_S:,} boat-steps/s per core at K = {GRID_RUNS}: "
          f"{'met' if ok else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
