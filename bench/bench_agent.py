"""Benchmark of the agent's share of a frame: lookup of the nearest of m generators, selection, updates.

SharedAgent.step for 3 boats (one teacher, two robots) in the TEACH phase, where
all three transitions update Q and both robots select, at m = 500 and a 72-value
state. Reported per frame and per boat-step (frame / 3), as the best of several
repeats (the machine is shared; the best repeat is the least disturbed). Target:
<= 10 us per boat-step (the issue); the headless trainer's budget for this share is
~15 us per frame. Exits 1 if the target is missed.

Run: NUMBA_CACHE_DIR=build/numba_cache .venv/bin/python bench/bench_agent.py [--m 500] [--frames 20000]
"""

from __future__ import annotations

import argparse
import statistics
import sys

import numpy as np
from sail_agent.core import AgentConfig, Discretiser, Phase, SharedAgent
from sail_sim.core import WorldConfig, default_course, describe
from timing import per_call_us

BOATS = ["teacher", "robot1", "robot2"]
TARGET_US_PER_BOAT_STEP = 10.0


def make_agent(m: int, state_size: int) -> tuple[SharedAgent, np.random.Generator]:
    rng = np.random.default_rng(0)
    world = describe(WorldConfig(), default_course(), BOATS)
    config = AgentConfig(m=m, teach_rounds=10**9, total_steps=10**12, seed=1).in_world(world)
    partition = Discretiser(rng.normal(size=(m, state_size)))
    agent = SharedAgent(config, BOATS, ["teacher"], state_size, discretiser=partition)
    agent.schedule.phase = Phase.TEACH  # skip recording: measure the steady state
    return agent, rng


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--m", type=int, default=500)
    parser.add_argument("--state-size", type=int, default=72)
    parser.add_argument("--frames", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)

    agent, rng = make_agent(args.m, args.state_size)
    states = rng.normal(size=(1024, len(BOATS), args.state_size))
    rewards = np.full(len(BOATS), -1.0)
    applied = np.full(len(BOATS), 1, dtype=np.int64)
    cells = np.empty(len(BOATS), dtype=np.int64)
    agent.step(states[0], rewards, applied)  # compile / load the numba cache

    def frame(k):
        agent.step(states[k & 1023], rewards, applied)

    def lookup(k):
        agent.discretiser.nearest(states[k & 1023], cells)

    step_times = per_call_us(frame, args.frames, args.repeats)
    lookup_times = per_call_us(lookup, args.frames, args.repeats)
    assert agent.phase is Phase.TEACH and np.count_nonzero(agent.q) > 0
    best, median = min(step_times), statistics.median(step_times)
    per_boat = best / len(BOATS)
    print(f"SharedAgent.step, {len(BOATS)} boats, m = {args.m}, D = {args.state_size}, "
          f"{args.frames} frames x {args.repeats} repeats")
    print(f"  per frame:      best {best:6.2f} us, median {median:6.2f} us")
    print(f"  per boat-step:  best {per_boat:6.2f} us (target <= {TARGET_US_PER_BOAT_STEP:.0f} us)")
    print(f"  Discretiser.nearest alone (public API, its own input checks): best {min(lookup_times):6.2f} us "
          "per call for 3 boats")
    print(f"  => {1e6 / best:,.0f} frames/s, {len(BOATS) * 1e6 / best:,.0f} boat-steps/s for the agent alone")
    return 0 if per_boat <= TARGET_US_PER_BOAT_STEP else 1


if __name__ == "__main__":
    sys.exit(main())
