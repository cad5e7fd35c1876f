"""Greedy evaluation of a trained run: K rounds without updates from varied starts, per boat.

In each of the K evaluation rounds every boat (the robots and the teacher) starts from a varied start and sails R =
``evaluate_rounds_in_a_row`` rounds in a row without being put back between them, so the legs that begin where a
round ended are sailed too; the contact rule is the world's (with ``contact_resets_to_start`` a boat that touches
is put back to its course start by the World and sails on, and that round is not clean). A boat's sequence ends
when it has done R rounds, or after R x ``evaluate_max_steps`` frames (its rounds not completed count as not
clean). Two figures come from the same sequences: the first round's (completed within ``evaluate_max_steps``
frames, the keys of ``_rates``) and all K x R rounds' (``in_a_row``); with R = 1 they are the same rounds. The
first rounds do not depend on R, except under varied wind, whose one process runs on through the longer sequences,
so later evaluation rounds meet another stretch of it. The Wilson interval of the K x R rounds treats them as
independent trials, though the rounds of one sequence share a boat and its start.

Conditions: the training course and world; with ``evaluate_held_out`` also the same course under
wind shifts and gusts (``HELD_OUT_WIND``) and a course no training run sails
(``evaluate_held_out_course``, by default sail_sim's ``course_lake.yaml``). For each, the robots'
clean-round rate (a round completed without a boundary contact) with its 95 % Wilson interval,
frames per completed round beside the scripted teacher's frames from the same starts, and boundary
contacts per 10,000 frames.
"""

from __future__ import annotations

from dataclasses import replace
import json
import math
import os
from pathlib import Path
import time

import numpy as np
from sail_agent.core import SharedAgent
from sail_perception.core import NearnessFourier
from sail_sim.core import Course, World, shipped_course
from sail_sim.core.starts import jittered_start

from sail_bringup.exp_config import ExperimentConfig, lake_course
from sail_bringup.exp_files import CHECKPOINT_NAME
from sail_bringup.exp_loop import C_CONTACTS, C_ROUNDS, FrameLoop, make_autopilot

SETTINGS = ("evaluate_rounds", "evaluate_rounds_in_a_row", "evaluate_max_steps", "evaluate_start_jitter_m",
            "evaluate_heading_jitter_deg", "evaluate_held_out", "evaluate_held_out_course", "evaluate_lakes")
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
        "in_a_row": _in_a_row_rates([r["in_a_row"] for r in records]),
    }


def _in_a_row_rates(sequences: list[dict]) -> dict:
    """The rounds in a row of ``sequences`` (records' ``in_a_row``): clean share of all rounds asked for, with
    its Wilson interval; frames per round and the ratio to the teacher's over the sequences that completed
    every round (the ratio only where the teacher did too, from the same start)."""
    n = sum(s["rounds"] for s in sequences)
    clean = sum(s["clean"] for s in sequences)
    completed = sum(s["completed"] for s in sequences)
    frames = sum(s["frames"] for s in sequences)
    done = [s for s in sequences if s["steps"] is not None]
    paired = [s for s in done if s.get("teacher_steps")]
    return {
        "rounds": n,
        "clean": clean,
        "rate": clean / n if n else None,
        "interval": wilson_interval(clean, n),
        "completed": completed,
        "completion_rate": completed / n if n else None,
        "mean_steps_per_round": float(np.mean([s["steps"] / s["rounds"] for s in done])) if done else None,
        "teacher_steps_same_starts": float(np.mean([s["teacher_steps"] / s["rounds"] for s in paired]))
        if paired else None,
        "steps_ratio_to_teacher": float(sum(s["steps"] for s in paired) / sum(s["teacher_steps"] for s in paired))
        if paired else None,
        "contacts_per_10k_frames": (1e4 * sum(s["boundary_contacts"] for s in sequences) / frames) if frames else None,
    }


def _evaluation_loop(config: ExperimentConfig, checkpoint: Path, course, world_config) -> FrameLoop:
    t = config.trainer
    state_size = NearnessFourier(config.perception).state_size
    agent = SharedAgent.load(checkpoint, replace(config.agent, evaluate=True), t.boats, t.teacher_boats,
                             state_size)
    alone = replace(config, agent=replace(config.agent, takeover=False))  # the robots sail alone
    return FrameLoop(alone, World(world_config, course, t.boats), agent, make_autopilot(config, course))


def teacher_round_frames(config: ExperimentConfig, course, world_config, start, rounds: int = 1) -> list[int]:
    """The frames after which the scripted teacher, alone from ``start``, completes each of ``rounds`` rounds in
    a row (fewer if not all within ``rounds`` x evaluate_max_steps frames)."""
    world = World(world_config, course, ("teacher",))
    world.place_boat(0, *start)
    pilot = make_autopilot(config, course, world_config)
    command = np.zeros(1)
    done = []
    for frame in range(rounds * config.trainer.evaluate_max_steps):
        command[0] = pilot.yaw_rates_radps[pilot.act(world.observe(), 0)]
        if world.step(command).round_complete[0]:
            done.append(frame + 1)
            if len(done) == rounds:
                break
    return done


def _sail_rounds(config: ExperimentConfig, loop: FrameLoop, course, starts: np.ndarray, rounds: int,
                 track: np.ndarray | None) -> tuple[int, np.ndarray]:
    """Every boat from its start, not put back, until each has completed ``rounds`` rounds (or ``rounds`` x
    evaluate_max_steps frames). Returns the frames and each boat's contacts when the first evaluate_max_steps
    frames ended (or all boats' rounds before them): what a first round not completed by then is judged by."""
    t = config.trainer
    n = len(t.boats)
    loop.world.reset_boats(np.ones(n, dtype=bool))
    for b in range(n):
        loop.world.place_boat(b, *starts[b])
    loop.autopilot = make_autopilot(config, course)
    loop.rewards = np.zeros(n)
    loop.counts[:] = 0
    loop.round_log = []
    first = loop.run(t.evaluate_max_steps, track=track, track_every=t.track_every_steps, stop_when_rounds=rounds)
    first_contacts = loop.counts[C_CONTACTS].copy()
    if np.any(loop.counts[C_ROUNDS] < rounds):
        loop.run((rounds - 1) * t.evaluate_max_steps, stop_when_rounds=rounds)
    return first, first_contacts


def _first_round(ends: list[tuple[int, int]], frames: int, contacts: int, max_steps: int) -> dict:
    """The first round of a boat whose rounds ended at ``ends`` (frames, contacts so far), judged after
    ``frames`` (at most max_steps) frames, by which it had ``contacts`` contacts."""
    if ends and ends[0][0] <= max_steps:
        steps, contacts = ends[0]
        return {"completed": True, "steps": steps, "frames": steps, "boundary_contacts": contacts,
                "success": contacts == 0}
    return {"completed": False, "steps": None, "frames": frames, "boundary_contacts": contacts, "success": False}


def _in_a_row(ends: list[tuple[int, int]], rounds: int, frames: int, contacts: int) -> dict:
    """A boat's ``rounds`` rounds in a row, of which those at ``ends`` (frames, contacts so far) were completed;
    ``frames`` and ``contacts``: the sequence's when it ended without all of them."""
    per_round = np.diff([0, *(c for _, c in ends)]).tolist()
    complete = len(ends) == rounds
    return {"rounds": rounds, "completed": len(ends), "clean": per_round.count(0), "round_contacts": per_round,
            "steps": ends[-1][0] if complete else None, "frames": ends[-1][0] if complete else frames,
            "boundary_contacts": ends[-1][1] if complete else contacts}


def _evaluation_round(config: ExperimentConfig, loop: FrameLoop, course, starts: np.ndarray, k: int,
                      rounds: int, track: np.ndarray | None) -> list[dict]:
    """Evaluation round k: every boat from its start sails ``rounds`` rounds in a row; a record per boat, its
    first round's figures and its ``in_a_row``."""
    t = config.trainer
    begin = loop.frame
    first_frames, first_contacts = _sail_rounds(config, loop, course, starts, rounds, track)
    ends: dict[int, list[tuple[int, int]]] = {b: [] for b in range(len(t.boats))}
    for frame, boat, contacts in loop.round_log:
        if len(ends[boat]) < rounds:
            ends[boat].append((frame - begin, contacts))
    records = []
    for b, name in enumerate(t.boats):
        first = _first_round(ends[b], first_frames, int(first_contacts[b]), t.evaluate_max_steps)
        records.append({"round": k, "boat": name, **first, "start": [float(v) for v in starts[b]],
                        "in_a_row": _in_a_row(ends[b], rounds, loop.frame - begin, int(loop.counts[C_CONTACTS, b]))})
    return records


def _add_teacher_steps(config: ExperimentConfig, course, world_config, record: dict, rounds: int) -> None:
    """The scripted teacher's frames alone from a robot record's start: its first round (within
    evaluate_max_steps) and its ``rounds`` rounds in a row."""
    done = teacher_round_frames(config, course, world_config, record["start"], rounds)
    record["teacher_steps"] = done[0] if done and done[0] <= config.trainer.evaluate_max_steps else None
    record["in_a_row"]["teacher_steps"] = done[-1] if len(done) == rounds else None


def evaluate_condition(config: ExperimentConfig, checkpoint: Path, rounds: int, course, world_config,
                       track: np.ndarray | None = None, with_teacher: bool = True, in_a_row: int = 1) -> dict:
    """K greedy rounds of the checkpoint's robots (and the teacher) on ``course`` in ``world_config``, each boat
    sailing ``in_a_row`` rounds in a row in each; with ``with_teacher`` each robot's rounds are also sailed by
    the teacher alone from the same start. Nobody is restarted and the teacher takes over no robot: the robots
    sail on their own."""
    t = config.trainer
    world_config = replace(world_config, restart_every_rounds=0)
    loop = _evaluation_loop(config, checkpoint, course, world_config)
    rng = np.random.default_rng([config.agent.seed, 0x5A11E7A1])
    records = []
    for k in range(rounds):
        records += _evaluation_round(config, loop, course, varied_starts(config, course, rng), k, in_a_row,
                                     track if k == 0 else None)
    for r in records if with_teacher else ():
        if r["boat"] not in t.teacher_boats:
            _add_teacher_steps(config, course, world_config, r, in_a_row)
    return {
        "per_boat": {name: {"role": "teacher" if name in t.teacher_boats else "robot",
                            **_rates([r for r in records if r["boat"] == name])} for name in t.boats},
        "robots": _rates([r for r in records if r["boat"] not in t.teacher_boats]),
        "teacher": _rates([r for r in records if r["boat"] in t.teacher_boats]),
        "records": records,
    }


def curve_point(config: ExperimentConfig, checkpoint: Path, step: int) -> dict:
    """A point of the learning curve: the greedy clean-round rate of a training checkpoint's robots, first rounds
    only (one round per boat and evaluation round, the cheap figure)."""
    robots = evaluate_condition(config, checkpoint, config.trainer.curve_rounds, config.make_course(),
                                config.world, with_teacher=False)["robots"]
    return {"step": step, "rounds": robots["rounds"], "success_rate": robots["success_rate"],
            "success_interval": robots["success_interval"], "mean_steps_per_round": robots["mean_steps_per_round"]}


def evaluation_settings(trainer) -> dict:
    """The trainer's evaluation settings as summary.json holds them (``evaluate_lakes`` only when it has lakes, as
    the run's config holds it)."""
    settings = json.loads(json.dumps({name: getattr(trainer, name) for name in SETTINGS}))
    if not settings["evaluate_lakes"]:
        del settings["evaluate_lakes"]
    return settings


def held_out_conditions(config: ExperimentConfig) -> dict:
    """{name: (course, world config)} of the held-out evaluations the config asks for: the wind and the held-out
    course (``evaluate_held_out``), and ``lake<seed>`` for every seed of ``evaluate_lakes``."""
    conditions = {}
    if config.trainer.evaluate_held_out:
        conditions["wind"] = (config.make_course(), replace(config.world, **HELD_OUT_WIND))
        conditions["course"] = (Course.from_yaml(config.trainer.evaluate_held_out_course
                                                 or shipped_course("course_lake")), config.world)
    for seed in config.trainer.evaluate_lakes:
        conditions[f"lake{seed}"] = (lake_course(seed, config.world), config.world)
    return conditions


def pooled_lakes(config: ExperimentConfig, held_out: dict) -> dict | None:
    """The robots' figures over every ``evaluate_lakes`` lake's rounds together (None without such lakes)."""
    if not config.trainer.evaluate_lakes:
        return None
    t = config.trainer
    records = [r for seed in t.evaluate_lakes for r in held_out[f"lake{seed}"]["records"]
               if r["boat"] not in t.teacher_boats]
    return {"lakes": list(t.evaluate_lakes), **_rates(records)}


def evaluate_run(config: ExperimentConfig, folder: str | os.PathLike, rounds: int) -> dict:
    """K greedy rounds (no updates) with a trained run's final checkpoint, from varied starts; every boat
    sails evaluate_rounds_in_a_row rounds in a row per evaluation round. A round succeeds when the boat
    completes it without touching the boundary; a first round fails after evaluate_max_steps frames, a
    sequence ends after that many per round. Then the held-out conditions, if asked."""
    t = config.trainer
    checkpoint = Path(folder) / CHECKPOINT_NAME
    first_track = np.full((-(-t.evaluate_max_steps // t.track_every_steps), len(t.boats), 3), np.nan)
    started = time.perf_counter()
    r = t.evaluate_rounds_in_a_row
    result = evaluate_condition(config, checkpoint, rounds, config.make_course(), config.world, first_track,
                                in_a_row=r)
    result["held_out"] = {name: evaluate_condition(config, checkpoint, rounds, course, world, in_a_row=r)
                          for name, (course, world) in held_out_conditions(config).items()}
    result["held_out_lakes"] = pooled_lakes(config, result["held_out"])
    settings = {**evaluation_settings(t), "evaluate_rounds": rounds}
    return {"rounds": rounds, "settings": settings, "wall_time_s": time.perf_counter() - started, **result,
            "track_every_steps": t.track_every_steps, "_track": first_track}


def varied_starts(config: ExperimentConfig, course, rng: np.random.Generator) -> np.ndarray:
    """(B, 3) start poses: each boat's course start moved uniformly within a disc and turned within
    +- the heading jitter, kept inside the area, clear of the boundary and outside every target."""
    t = config.trainer
    return np.array([jittered_start(course, course.starts[b % len(course.starts)], t.evaluate_start_jitter_m,
                                    t.evaluate_heading_jitter_deg, rng) for b in range(len(t.boats))])
