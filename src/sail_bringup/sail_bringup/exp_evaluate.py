"""Greedy evaluation of a trained run: K rounds without updates from varied starts, per boat."""

from __future__ import annotations

from dataclasses import replace
import math
import os
from pathlib import Path
import time

import numpy as np
from sail_agent.core import SharedAgent
from sail_perception.core import NearnessFourier
from sail_sim.core import MIN_START_CLEARANCE_M, World

from sail_bringup.exp_config import ExperimentConfig
from sail_bringup.exp_files import CHECKPOINT_NAME
from sail_bringup.exp_loop import C_CONTACTS, FrameLoop, make_autopilot

SETTINGS = ("evaluate_rounds", "evaluate_max_steps", "evaluate_start_jitter_m", "evaluate_heading_jitter_deg")


def _rates(records: list[dict]) -> dict:
    steps = [r["steps"] for r in records if r["completed"]]
    return {
        "rounds": len(records),
        "success_rate": sum(r["success"] for r in records) / len(records) if records else None,
        "completion_rate": sum(r["completed"] for r in records) / len(records) if records else None,
        "mean_steps_per_round": float(np.mean(steps)) if steps else None,
        "mean_boundary_contacts": float(np.mean([r["boundary_contacts"] for r in records])) if records else None,
    }


def _evaluation_loop(config: ExperimentConfig, folder: Path, course) -> FrameLoop:
    t = config.trainer
    state_size = NearnessFourier(config.perception).state_size
    agent = SharedAgent.load(folder / CHECKPOINT_NAME, replace(config.agent, evaluate=True), t.boats,
                             t.teacher_boats, state_size)
    return FrameLoop(config, World(config.world, course, t.boats), agent,
                     make_autopilot(config, course))


def _one_round(config: ExperimentConfig, loop: FrameLoop, course, starts: np.ndarray, k: int,
               track: np.ndarray | None) -> list[dict]:
    """Every boat from its start until each has completed a round (or evaluate_max_steps)."""
    t = config.trainer
    n = len(t.boats)
    loop.world.reset_boats(np.ones(n, dtype=bool))
    for b in range(n):
        loop.world.place_boat(b, *starts[b])
    loop.autopilot = make_autopilot(config, course)
    loop.rewards = np.zeros(n)
    loop.counts[:] = 0
    loop.round_log = []
    begin = loop.frame
    loop.run(t.evaluate_max_steps, track=track, track_every=t.track_every_steps, stop_when_all_rounds=True)
    first_round = {}
    for frame, boat, contacts in loop.round_log:
        first_round.setdefault(boat, (frame - begin, contacts))
    records = []
    for b, name in enumerate(t.boats):
        done = b in first_round
        steps, contacts = first_round.get(b, (None, int(loop.counts[C_CONTACTS, b])))
        records.append({"round": k, "boat": name, "completed": done, "steps": steps,
                        "boundary_contacts": contacts, "success": done and contacts == 0,
                        "start": [float(v) for v in starts[b]]})
    return records


def evaluate_run(config: ExperimentConfig, folder: str | os.PathLike, rounds: int) -> dict:
    """K greedy rounds (no updates) with a trained run's final checkpoint, from varied starts; every boat
    sails one round per evaluation round. A round succeeds when the boat completes it without touching
    the boundary; it fails after evaluate_max_steps frames."""
    t = config.trainer
    course = config.make_course()
    loop = _evaluation_loop(config, Path(folder), course)
    rng = np.random.default_rng([config.agent.seed, 0x5A11E7A1])
    first_track = np.full((-(-t.evaluate_max_steps // t.track_every_steps), len(t.boats), 3), np.nan)
    started = time.perf_counter()
    records = []
    for k in range(rounds):
        starts = varied_starts(config, course, rng)
        records += _one_round(config, loop, course, starts, k, first_track if k == 0 else None)
    settings = {name: getattr(t, name) for name in SETTINGS}
    settings["evaluate_rounds"] = rounds
    return {
        "rounds": rounds, "settings": settings, "wall_time_s": time.perf_counter() - started,
        "per_boat": {name: {"role": "teacher" if name in t.teacher_boats else "robot",
                            **_rates([r for r in records if r["boat"] == name])} for name in t.boats},
        "robots": _rates([r for r in records if r["boat"] not in t.teacher_boats]),
        "teacher": _rates([r for r in records if r["boat"] in t.teacher_boats]),
        "records": records, "track_every_steps": t.track_every_steps, "_track": first_track,
    }


def varied_starts(config: ExperimentConfig, course, rng: np.random.Generator) -> np.ndarray:
    """(B, 3) start poses: each boat's course start moved uniformly within a disc and turned within
    +- the heading jitter, kept inside the area, clear of the boundary and outside every target."""
    t = config.trainer
    out = np.empty((len(t.boats), 3))
    for b in range(len(t.boats)):
        x0, y0, yaw0 = course.starts[b % len(course.starts)]
        x, y, yaw = x0, y0, yaw0
        for _ in range(1000):
            r = t.evaluate_start_jitter_m * math.sqrt(rng.random())
            a = 2.0 * math.pi * rng.random()
            xy = np.array([[x0 + r * math.cos(a), y0 + r * math.sin(a)]])
            heading = yaw0 + math.radians(t.evaluate_heading_jitter_deg) * (2.0 * rng.random() - 1.0)
            if (course.inside_area(xy)[0] and course.distance_to_boundary(xy)[0] >= MIN_START_CLEARANCE_M
                    and not any(course.inside_target(i, xy)[0] for i in range(len(course.targets)))):
                x, y, yaw = xy[0, 0], xy[0, 1], heading
                break
        out[b] = (x, y, yaw)
    return out
