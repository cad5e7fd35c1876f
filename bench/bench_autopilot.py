"""Benchmark of the scripted teacher (sail_teleop.core.Autopilot): its cost per frame and its sailing.

Cost: ``Autopilot.act`` over the frames of a recorded trajectory (3 rounds on the default course
from its first start), in both call forms: ``act(obs, boat)`` (the headless trainer's) and
``act(pose, velocity, wind)`` (autopilot_node's). Best of several repeats (the machine is shared:
the best repeat is the least disturbed), median beside it. The trainer's whole pipeline must
reach 50,000 boat-steps/s, i.e. 60 us per frame of 3 boats for world, perception, agent and
teacher together; the teacher's share target is <= 10 us per call.

Sailing: ``--starts`` (50) seeded random starts (15 m clear of the boundary, at rest, heading
outside the dead zone) on the default course, 2 rounds each: the share of rounds without
boundary contact (target >= 95%) and the steps per round, beside the paper's human
(1,424.8 +- 36.1 steps per round).

Exits 1 on a missed target.
Run: NUMBA_CACHE_DIR=build/numba_cache .venv/bin/python bench/bench_autopilot.py [--starts 50]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import statistics
import sys
import time

os.environ.setdefault("NUMBA_CACHE_DIR", str(Path(__file__).resolve().parents[1] / "build" / "numba_cache"))

import numpy as np  # noqa: E402
from sail_sim.core import World, WorldConfig, default_course  # noqa: E402
from sail_teleop.core import Autopilot  # noqa: E402
from sail_teleop.core.evaluation import round_figures  # noqa: E402

PAPER_HUMAN = (1424.8, 36.1)
ACT_TARGET_US = 10.0
CLEAN_TARGET = 0.95


def record(frames: int):
    """Observations of a trajectory the autopilot sails itself."""
    course, config = default_course(), WorldConfig()
    world = World(config, course, ("teacher",))
    pilot = Autopilot(course, config)
    observations = []
    cmd = np.zeros(1)
    for _ in range(frames):
        obs = world.observe()
        observations.append(obs)
        cmd[0] = pilot.yaw_rates_radps[pilot.act(obs, 0)]
        world.step(cmd)
    return course, config, observations


def time_act(course, config, observations, repeats: int) -> tuple[list[float], list[float]]:
    """Microseconds per call, per repeat, for both call forms."""
    by_obs, by_arrays = [], []
    arrays = [(o.pose[0].copy(), o.velocity_body[0].copy(), o.true_wind_map.copy()) for o in observations]
    for _ in range(repeats):
        pilot = Autopilot(course, config)
        act = pilot.act
        t = time.perf_counter()
        for obs in observations:
            act(obs, 0)
        by_obs.append((time.perf_counter() - t) / len(observations) * 1e6)
        pilot = Autopilot(course, config)
        act = pilot.act
        t = time.perf_counter()
        for pose, velocity, wind in arrays:
            act(pose, velocity, wind)
        by_arrays.append((time.perf_counter() - t) / len(arrays) * 1e6)
    return by_obs, by_arrays


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=50, help="seeded random starts, 2 rounds each")
    parser.add_argument("--repeats", type=int, default=7, help="timing repeats")
    args = parser.parse_args()
    ok = True

    course, config, observations = record(5400)
    time_act(course, config, observations[:100], 1)  # compile and warm up
    by_obs, by_arrays = time_act(course, config, observations, args.repeats)
    print(f"act(obs, boat)            best {min(by_obs):6.2f} us  median {statistics.median(by_obs):6.2f} us "
          f"({len(observations)} frames x {args.repeats})")
    print(f"act(pose, velocity, wind) best {min(by_arrays):6.2f} us  median {statistics.median(by_arrays):6.2f} us")
    if min(by_obs) > ACT_TARGET_US:
        print(f"MISSED: act takes {min(by_obs):.2f} us > {ACT_TARGET_US} us")
        ok = False

    t = time.perf_counter()
    f = round_figures(course, config, n_starts=args.starts, rounds_per_start=2, seed=0)
    elapsed = time.perf_counter() - t
    print(f"default course, {f.rounds} rounds from {args.starts} seeded starts ({elapsed:.1f} s): "
          f"{f.clean_fraction:.1%} without boundary contact, {f.stalls} stalls, {f.incomplete} incomplete")
    print(f"steps per round {f.steps_mean:.1f} +- {f.steps_std:.1f}; first round from the start "
          f"{f.first_steps_mean:.1f} +- {f.first_steps_std:.1f}; full target-to-target rounds "
          f"{f.full_steps_mean:.1f} +- {f.full_steps_std:.1f}; paper's human {PAPER_HUMAN[0]} +- {PAPER_HUMAN[1]}")
    if f.clean_fraction < CLEAN_TARGET or f.incomplete:
        print(f"MISSED: {f.clean_fraction:.1%} clean rounds (target {CLEAN_TARGET:.0%}), {f.incomplete} incomplete")
        ok = False
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
