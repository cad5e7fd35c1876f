"""Greedy evaluation of a trained run: K rounds without updates from varied starts, per boat.

Conditions: the training course and world; with ``evaluate_held_out`` also the same course under
wind shifts and gusts (``HELD_OUT_WIND``) and a course no training run sails
(``evaluate_held_out_course``, by default sail_sim's ``course_lake.yaml``). For each, the robots'
clean-round rate (a round completed without a boundary contact) with its 95 % Wilson interval,
frames per completed round beside the scripted teacher's frames from the same starts, and boundary
contacts per 10,000 frames.
"""

from __future__ import annotations

from dataclasses import replace
import math
import os
from pathlib import Path
import time

import numpy as np
from sail_agent.core import SharedAgent
from sail_perception.core import NearnessFourier
from sail_sim.core import Course, World, shipped_course
from sail_sim.core.starts import jittered_start

from sail_bringup.exp_config import ExperimentConfig
from sail_bringup.exp_files import CHECKPOINT_NAME
from sail_bringup.exp_loop import C_CONTACTS, FrameLoop, make_autopilot

SETTINGS = ("evaluate_rounds", "evaluate_max_steps", "evaluate_start_jitter_m", "evaluate_heading_jitter_deg",
            "evaluate_held_out", "evaluate_held_out_course")
HELD_OUT_WIND = {"wind_shift_std_deg": 10.0, "wind_gust_std_fraction": 0.2}
WILSON_Z = 1.959963984540054  # the normal quantile of a two-sided 95 % interval


def wilson_interval(successes: int, n: int, z: float = WILSON_Z) -> tuple[float, float] | None:
    """The Wilson score interval of a binomial proportion (None for n = 0)."""
    if n == 0:
        return None
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def _rates(records: list[dict]) -> dict:
    steps = [r["steps"] for r in records if r["completed"]]
    successes = sum(r["success"] for r in records)
    frames = sum(r["frames"] for r in records)
    teacher = [r["teacher_steps"] for r in records if r["completed"] and r.get("teacher_steps")]
    mine = [r["steps"] for r in records if r["completed"] and r.get("teacher_steps")]
    return {
        "rounds": len(records),
        "successes": successes,
        "success_rate": successes / len(records) if records else None,
        "success_interval": wilson_interval(successes, len(records)),
        "completion_rate": sum(r["completed"] for r in records) / len(records) if records else None,
        "mean_steps_per_round": float(np.mean(steps)) if steps else None,
        "teacher_steps_same_starts": float(np.mean(teacher)) if teacher else None,
        "steps_ratio_to_teacher": float(np.sum(mine) / np.sum(teacher)) if teacher else None,
        "mean_boundary_contacts": float(np.mean([r["boundary_contacts"] for r in records])) if records else None,
        "contacts_per_10k_frames": (1e4 * sum(r["boundary_contacts"] for r in records) / frames) if frames else None,
    }


def _evaluation_loop(config: ExperimentConfig, checkpoint: Path, course, world_config) -> FrameLoop:
    t = config.trainer
    state_size = NearnessFourier(config.perception).state_size
    agent = SharedAgent.load(checkpoint, replace(config.agent, evaluate=True), t.boats, t.teacher_boats,
                             state_size)
    return FrameLoop(config, World(world_config, course, t.boats), agent, make_autopilot(config, course))


def teacher_steps(config: ExperimentConfig, course, world_config, start) -> int | None:
    """Frames the scripted teacher takes for a round from ``start`` alone (None: not within evaluate_max_steps)."""
    world = World(world_config, course, ("teacher",))
    world.place_boat(0, *start)
    pilot = make_autopilot(config, course, world_config)
    command = np.zeros(1)
    for frame in range(config.trainer.evaluate_max_steps):
        command[0] = pilot.yaw_rates_radps[pilot.act(world.observe(), 0)]
        if world.step(command).round_complete[0]:
            return frame + 1
    return None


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
                        "frames": steps if done else loop.frame - begin,
                        "boundary_contacts": contacts, "success": done and contacts == 0,
                        "start": [float(v) for v in starts[b]]})
    return records


def evaluate_condition(config: ExperimentConfig, checkpoint: Path, rounds: int, course, world_config,
                       track: np.ndarray | None = None, with_teacher: bool = True) -> dict:
    """K greedy rounds of the checkpoint's robots (and the teacher) on ``course`` in ``world_config``; with
    ``with_teacher`` each robot round is also sailed by the teacher alone from the same start."""
    t = config.trainer
    loop = _evaluation_loop(config, checkpoint, course, world_config)
    rng = np.random.default_rng([config.agent.seed, 0x5A11E7A1])
    records = []
    for k in range(rounds):
        records += _one_round(config, loop, course, varied_starts(config, course, rng), k,
                              track if k == 0 else None)
    for r in records if with_teacher else ():
        if r["boat"] not in t.teacher_boats:
            r["teacher_steps"] = teacher_steps(config, course, world_config, r["start"])
    return {
        "per_boat": {name: {"role": "teacher" if name in t.teacher_boats else "robot",
                            **_rates([r for r in records if r["boat"] == name])} for name in t.boats},
        "robots": _rates([r for r in records if r["boat"] not in t.teacher_boats]),
        "teacher": _rates([r for r in records if r["boat"] in t.teacher_boats]),
        "records": records,
    }


def curve_point(config: ExperimentConfig, checkpoint: Path, step: int) -> dict:
    """A point of the learning curve: the greedy clean-round rate of a training checkpoint's robots."""
    robots = evaluate_condition(config, checkpoint, config.trainer.curve_rounds, config.make_course(),
                                config.world, with_teacher=False)["robots"]
    return {"step": step, "rounds": robots["rounds"], "success_rate": robots["success_rate"],
            "success_interval": robots["success_interval"], "mean_steps_per_round": robots["mean_steps_per_round"]}


def held_out_conditions(config: ExperimentConfig) -> dict:
    """{name: (course, world config)} of the held-out evaluations the config asks for."""
    if not config.trainer.evaluate_held_out:
        return {}
    return {"wind": (config.make_course(), replace(config.world, **HELD_OUT_WIND)),
            "course": (Course.from_yaml(config.trainer.evaluate_held_out_course or shipped_course("course_lake")),
                       config.world)}


def evaluate_run(config: ExperimentConfig, folder: str | os.PathLike, rounds: int) -> dict:
    """K greedy rounds (no updates) with a trained run's final checkpoint, from varied starts; every boat
    sails one round per evaluation round. A round succeeds when the boat completes it without touching
    the boundary; it fails after evaluate_max_steps frames. Then the held-out conditions, if asked."""
    t = config.trainer
    checkpoint = Path(folder) / CHECKPOINT_NAME
    first_track = np.full((-(-t.evaluate_max_steps // t.track_every_steps), len(t.boats), 3), np.nan)
    started = time.perf_counter()
    result = evaluate_condition(config, checkpoint, rounds, config.make_course(), config.world, first_track)
    result["held_out"] = {name: evaluate_condition(config, checkpoint, rounds, course, world)
                          for name, (course, world) in held_out_conditions(config).items()}
    settings = {name: getattr(t, name) for name in SETTINGS}
    settings["evaluate_rounds"] = rounds
    return {"rounds": rounds, "settings": settings, "wall_time_s": time.perf_counter() - started, **result,
            "track_every_steps": t.track_every_steps, "_track": first_track}


def varied_starts(config: ExperimentConfig, course, rng: np.random.Generator) -> np.ndarray:
    """(B, 3) start poses: each boat's course start moved uniformly within a disc and turned within
    +- the heading jitter, kept inside the area, clear of the boundary and outside every target."""
    t = config.trainer
    return np.array([jittered_start(course, course.starts[b % len(course.starts)], t.evaluate_start_jitter_m,
                                    t.evaluate_heading_jitter_deg, rng) for b in range(len(t.boats))])
