"""Benchmark of the headless trainer: the whole pipeline per boat-step, beside a plain NumPy reference.

Pipeline: sail-experiment's frame loop (``exp_trainer.FrameLoop``) for 3 boats in the TEACH
phase at m = 500: physics and referee, both scans (360 rays each), nearness Fourier state,
the nearest of 500 generators, selection for both robots, three Q updates, the scripted
teacher and the trainer's own bookkeeping. The partition comes from a real recording round
of the teacher, as in a run. Also a per-frame breakdown by core (each call timed with
perf_counter in the loop's order; the sum exceeds the plain loop by the timers' own cost).

Reference, same run, same math, boat by boat in plain NumPy: the physics of bench_sim's
NumpyReferenceWorld with its rays x edges scans (sail_sim.core.reference), the Fourier
coefficients by bench_perception's per-boat loop (exp and one matrix product per signal),
brute-force nearest generator (``argmin`` of squared distances), the mixture selection
(greedy, else softmax) and the update, for every boat.

Target: >= 50,000 boat-steps/s per core for the pipeline (60 us per 3-boat frame),
about 13x the reference. Exits 1 when the target is missed. Best of ``--repeats`` (the
machine is shared: the best repeat is the least disturbed).

Run: NUMBA_CACHE_DIR=build/numba_cache .venv/bin/python bench/bench_pipeline.py [--frames 20000]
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

from bench_perception import per_boat_loop_reference  # noqa: E402
from bench_sim import NumpyReferenceWorld  # noqa: E402
import numpy as np  # noqa: E402
from sail_agent.core import LEARNERS, AgentConfig, Phase, SharedAgent, action_of_yaw_rate, yaw_rate_of_action  # noqa: E402
from sail_bringup.exp_config import ExperimentConfig, TrainerConfig, learner_world  # noqa: E402
from sail_bringup.exp_loop import FrameLoop, _tally, make_autopilot  # noqa: E402
from sail_perception.core import NearnessFourier  # noqa: E402
from sail_sim.core import World, WorldConfig  # noqa: E402
from timing import per_call_us  # noqa: E402

TARGET_BOAT_STEPS_PER_S = 50_000
BOATS = ("teacher", "robot1", "robot2")


def pipeline(m: int, wire_exact: bool = False, learner: str = "paper", seed: int = 0,
             wind_varies: bool = False) -> FrameLoop:
    """A FrameLoop past its recording round, in TEACH for as long as the benchmark runs (a variant whose teacher
    takes robots over: in ANCHOR, where it does, after one teaching round); ``seed`` the agent's and the
    world's, whose wind shifts and gusts (``wind_varies``) it draws."""
    takes_over = AgentConfig.preset(learner).takeover
    world = WorldConfig(**learner_world(learner), seed=seed,
                        wind_shift_std_deg=10.0 if wind_varies else 0.0,
                        wind_gust_std_fraction=0.2 if wind_varies else 0.0)
    schedule = {"teach_rounds": 1, "anchor_steps": 10**12} if takes_over else {"teach_rounds": 10**9}
    config = ExperimentConfig(agent=AgentConfig.preset(learner, m=m, seed=seed, total_steps=10**12, **schedule),
                              world=world, trainer=TrainerConfig())
    if wire_exact:
        from dataclasses import replace

        config = replace(config, trainer=replace(config.trainer, wire_exact=True))
    course = config.make_course()
    loop = FrameLoop(config, World(config.world, course, BOATS), SharedAgent(config.agent, BOATS, ["teacher"], 72),
                     make_autopilot(config, course))
    while loop.agent.phase is not (Phase.ANCHOR if takes_over else Phase.TEACH):
        loop.run(100)
    loop.run(2_000)  # warm: every kernel compiled or loaded, caches filled
    return loop


def time_pipeline(loop: FrameLoop, frames: int, repeats: int) -> float:
    """Best microseconds per frame of FrameLoop.run."""
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        loop.run(frames)
        best = min(best, (time.perf_counter() - start) / frames * 1e6)
    return best


def breakdown(loop: FrameLoop, frames: int) -> dict[str, float]:
    """Microseconds per frame of each call of FrameLoop.run, in its order (timed one by one)."""
    world, agent, autopilot, perception = loop.world, loop.agent, loop.autopilot, loop.perception
    names = ("world.observe", "perception.state", "action_of_yaw_rate (memoised)", "agent.step",
             "autopilot.act", "yaw_rate_of_action (memoised)", "world.step", "trainer bookkeeping")
    totals = dict.fromkeys(names, 0.0)
    rewards = loop.rewards
    clock = time.perf_counter
    for _ in range(frames):
        t0 = clock()
        obs = world.observe()
        t1 = clock()
        x = perception.state(obs.target_ranges, obs.boundary_ranges, obs.apparent_wind_body)
        t2 = clock()
        applied = loop._applied(obs.applied_yaw_rate_radps)
        t3 = clock()
        decision = agent.step(x, rewards, applied)
        t4 = clock()
        actions = decision.actions
        actions[loop.teacher] = autopilot.act(obs, loop.teacher)
        t5 = clock()
        rates = loop._rates(actions)
        t6 = clock()
        result = world.step(rates)
        t7 = clock()
        rewards = result.reward
        _tally(result.target_reached, result.round_complete, result.boundary_contact, result.stall, loop.counts)
        t8 = clock()
        for name, dt in zip(names, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5, t7 - t6, t8 - t7),
                            strict=True):
            totals[name] += dt
    loop.rewards = rewards
    return {name: total / frames * 1e6 for name, total in totals.items()}


def unmemoised_conversions_us(loop: FrameLoop, frames: int) -> tuple[float, float]:
    """What the two action conversions cost per frame when called on every frame (not memoised)."""
    rates = loop.world.observe().applied_yaw_rate_radps
    actions = np.array([0, 1, 2])
    start = time.perf_counter()
    turn = loop.turn_rate_radps
    for _ in range(frames):
        action_of_yaw_rate(rates, turn)
    middle = time.perf_counter()
    for _ in range(frames):
        yaw_rate_of_action(actions, turn)
    end = time.perf_counter()
    return (middle - start) / frames * 1e6, (end - middle) / frames * 1e6


class NumpyReferencePipeline:
    """The same math per boat in plain NumPy: physics, rays x edges, Fourier sums, brute-force nearest
    generator, mixture selection and the Q update, every boat acting and learning."""

    def __init__(self, generators: np.ndarray, config: ExperimentConfig):
        self.world = NumpyReferenceWorld(config.world, len(BOATS))
        self.nf = NearnessFourier(config.perception)
        self.state_of = per_boat_loop_reference(self.nf)
        self.generators = generators
        self.q = np.zeros((len(generators), 3))
        self.agent = config.agent
        self.rng = np.random.default_rng(0)
        self.prev = np.zeros(len(BOATS), dtype=int)
        self.prev_action = np.ones(len(BOATS), dtype=int)
        self.reward = np.full(len(BOATS), -1.0)
        self.turn = config.world.max_yaw_rate_radps

    def frame(self) -> None:
        a = self.agent
        target, boundary = self.world.observe()
        wind = np.zeros((len(BOATS), 2))
        for b in range(len(BOATS)):
            yaw = self.world.pose[b, 2]
            c, s = math.cos(yaw), math.sin(yaw)
            w = self.world.wind
            wind[b] = (c * w[0] + s * w[1] - self.world.vel[b, 0], -s * w[0] + c * w[1] - self.world.vel[b, 1])
        x = self.state_of(target, boundary, wind)
        actions = np.empty(len(BOATS), dtype=int)
        for b in range(len(BOATS)):
            cell = int(np.argmin(((self.generators - x[b]) ** 2).sum(axis=1)))
            q_old = self.q[self.prev[b], self.prev_action[b]]
            self.q[self.prev[b], self.prev_action[b]] = (1 - a.alpha) * q_old + a.alpha * (
                self.reward[b] + a.gamma * self.q[cell].max())
            row = self.q[cell]
            if self.rng.random() >= a.epsilon:
                best = np.flatnonzero(row == row.max())
                actions[b] = best[min(int(self.rng.random() * len(best)), len(best) - 1)]
            else:
                p = np.exp(a.beta * (row - row.max()))
                actions[b] = int(np.searchsorted(np.cumsum(p / p.sum()), self.rng.random()))
            self.prev[b], self.prev_action[b] = cell, actions[b]
        self.world.step(self.turn * (1 - actions))


def time_reference(ref: NumpyReferencePipeline, frames: int, repeats: int) -> float:
    return min(per_call_us(lambda _k: ref.frame(), frames, repeats))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--m", type=int, default=500)
    parser.add_argument("--frames", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--reference-frames", type=int, default=1_000)
    parser.add_argument("--learner", choices=LEARNERS, default="paper",
                        help="time this learner variant's loop beside the paper learner's, in the same run")
    args = parser.parse_args(argv)
    if args.learner != "paper":
        return compare_learner(args)

    n = len(BOATS)
    loop = pipeline(args.m)
    us = time_pipeline(loop, args.frames, args.repeats)
    wire = pipeline(args.m, wire_exact=True)
    us_wire = time_pipeline(wire, args.frames, args.repeats)
    parts = breakdown(loop, args.frames)
    raw_applied, raw_rates = unmemoised_conversions_us(loop, args.frames)
    ref = NumpyReferencePipeline(loop.agent.discretiser.generators, loop.config)
    ref.frame()
    us_ref = time_reference(ref, args.reference_frames, max(2, args.repeats // 2))

    rate, rate_wire, rate_ref = n / us * 1e6, n / us_wire * 1e6, n / us_ref * 1e6
    print(f"pipeline, {n} boats, m = {args.m}, TEACH phase (3 updates, 2 selections per frame):")
    print(f"  trainer loop        {us:8.1f} us/frame  {rate:10,.0f} boat-steps/s")
    print(f"  wire-exact loop     {us_wire:8.1f} us/frame  {rate_wire:10,.0f} boat-steps/s")
    print(f"  NumPy reference     {us_ref:8.1f} us/frame  {rate_ref:10,.0f} boat-steps/s")
    print(f"  ratio               {us_ref / us:8.1f} x")
    print("per-frame breakdown (each call timed alone):")
    for name, value in parts.items():
        print(f"  {name:32s} {value:6.1f} us")
    print(f"  {'sum':32s} {sum(parts.values()):6.1f} us")
    print(f"  (unmemoised: action_of_yaw_rate {raw_applied:.1f} us, yaw_rate_of_action {raw_rates:.1f} us)")
    seconds_per_run = 3_000_000 * us * 1e-6
    print(f"one paper run (3,000,000 frames): {seconds_per_run / 60:.1f} min; grid of 12 runs on 2 cores: "
          f"{6 * seconds_per_run / 60:.1f} min (24 runs, both discretisers: {12 * seconds_per_run / 60:.1f} min)")
    ok = rate >= TARGET_BOAT_STEPS_PER_S
    print(f"target >= {TARGET_BOAT_STEPS_PER_S:,} boat-steps/s: {'met' if ok else 'MISSED'}")
    return 0 if ok else 1


def compare_learner(args) -> int:
    """The loop with a learner variant against the paper learner's loop and the NumPy reference, all timed
    in this run; the two loops best of ``--repeats`` alternated repeats each."""
    n = len(BOATS)
    paper, variant = pipeline(args.m), pipeline(args.m, learner=args.learner)
    us_paper = us = math.inf
    for _ in range(args.repeats):  # alternated, so that a disturbed stretch of time hits both alike
        us_paper = min(us_paper, time_pipeline(paper, args.frames, 1))
        us = min(us, time_pipeline(variant, args.frames, 1))
    ref = NumpyReferencePipeline(paper.agent.discretiser.generators, paper.config)
    ref.frame()
    us_ref = time_reference(ref, args.reference_frames, max(2, args.repeats // 2))
    rate = n / us * 1e6
    print(f"pipeline, {n} boats, {variant.agent.phase.value.upper()} phase ({paper.agent.phase.value.upper()} for the "
          "paper learner):")
    print(f"  learner {args.learner:14s} {us:8.1f} us/frame  {rate:10,.0f} boat-steps/s")
    print(f"  paper learner, m = {args.m} {us_paper:8.1f} us/frame  {n / us_paper * 1e6:10,.0f} boat-steps/s")
    print(f"  NumPy reference      {us_ref:8.1f} us/frame  {n / us_ref * 1e6:10,.0f} boat-steps/s")
    print(f"  ratios: {args.learner} / paper learner {us / us_paper:.2f} (time), {us_paper / us:.2f} (rate); "
          f"reference / {args.learner} {us_ref / us:.1f} x")
    if variant.takeover is not None:
        print(f"  the teacher sailed a robot in {variant.takeover.frames_in_control:,} of the variant's frames")
    ok = rate >= TARGET_BOAT_STEPS_PER_S
    print(f"target >= {TARGET_BOAT_STEPS_PER_S:,} boat-steps/s: {'met' if ok else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
