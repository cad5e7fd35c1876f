"""The reference for realtime deadlines: the simplest 40 Hz loop this machine can run.

A process of its own that does nothing but sleep to each slot ``t0 + k / rate`` and note how
late it woke; after a late wake-up it takes every slot due by then at once (as sim_node's
catch-up does). A slot handled more than one period after it was due missed its deadline; each
missed slot is listed as [due, handled] on the monotonic clock (s), the clock the graph's hop logs
use, so that a benchmark can tell which of the graph's misses fell in a stall this loop suffered too.
Whatever this loop misses, no node can meet on the same machine at the same time: bench_graph
runs it alongside the graph and prints the graph's misses against it.

Run: .venv/bin/python bench/realtime_reference.py --seconds 10   (prints one JSON line)
"""

from __future__ import annotations

import argparse
import json
import time


def run(seconds: float, rate_hz: float = 40.0) -> dict:
    period = 1.0 / rate_hz
    start = time.monotonic()
    slots = int(seconds * rate_hz)
    lateness = []
    missed = []  # [due, handled] of each slot that missed its deadline
    k = 0
    while k < slots:
        delay = start + k * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        now = time.monotonic()
        while k < slots and start + k * period <= now:
            lateness.append(now - (start + k * period))
            if lateness[-1] > period:
                missed.append([round(start + k * period, 6), round(now, 6)])
            k += 1
    worst = max(lateness)
    return {"slots": slots, "missed_deadline": len(missed), "max_lateness_ms": round(worst * 1e3, 2),
            "missed": missed}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rate-hz", type=float, default=40.0)
    args = parser.parse_args(argv)
    print(json.dumps(run(args.seconds, args.rate_hz)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
