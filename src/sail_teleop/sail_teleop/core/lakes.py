"""The teacher's check of a generated lake: the first draw of a seed that the scripted teacher sails cleanly.

``sailable_lake(seed)`` draws ``sail_sim.core.draw_lake(seed, attempt)`` for attempt 0, 1, 2, ... and keeps
the first lake on which the scripted teacher, from seeded varied starts (``evaluation.random_start``),
completes every round in time and sails at least ``clean_fraction`` of them without a boundary contact.
The check sails in the world given (its contact rule matters) with the world's generator seeded by the lake
seed, so the lake of a seed does not depend on a run's own seed. Everything is seeded: the same arguments
give the same lake everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math

import numpy as np
from sail_sim.core import Course, LakeConfig, WorldConfig, draw_lake

from sail_teleop.core.autopilot import AutopilotConfig
from sail_teleop.core.evaluation import Sail, random_start

ROUNDS_PER_START = 2  # rounds sailed from each varied start: the first from the start, the next target to target
MAX_FRAMES_PER_ROUND = 6000  # a round that takes longer has failed (the default course's take under 1,800)
MAX_ATTEMPTS = 40  # draws of one seed before sailable_lake gives up


class UnsailableLakeError(ValueError):
    """No draw of a seed passed the teacher's check; the message lists each draw's reason."""


@dataclass(frozen=True)
class TeacherCheck:
    """What the scripted teacher did on one lake."""

    rounds: int  # rounds to sail
    completed: int  # rounds completed in time
    clean: int  # rounds completed without a boundary contact
    reason: str  # why the lake was refused ('' = kept)

    @property
    def clean_fraction(self) -> float:
        return self.clean / self.rounds


@dataclass(frozen=True)
class SailableLake:
    """A seed's lake as the teacher's check kept it, and the draws it refused before."""

    course: Course
    seed: int
    attempt: int  # the kept draw: draw_lake(seed, attempt) is the course
    clean_fraction: float  # the teacher's clean rounds / rounds on it
    rejected: tuple[tuple[int, str], ...]  # (attempt, reason) of every draw refused before it

    def to_dict(self) -> dict:
        """The course's YAML form (``Course.to_dict``): what a run's config holds."""
        return self.course.to_dict()


def teacher_check(course: Course, world_config: WorldConfig, starts_seed: tuple[int, ...], rounds: int = 20,
                  clean_fraction: float = 0.95, autopilot_config: AutopilotConfig | None = None) -> TeacherCheck:
    """Sail ``rounds`` rounds, ROUNDS_PER_START from each varied start k (drawn from
    ``default_rng([*starts_seed, k])``); stop as soon as the lake cannot pass: a round not completed in
    MAX_FRAMES_PER_ROUND, or more rounds with a contact than ``clean_fraction`` leaves."""
    allowed = rounds - math.ceil(clean_fraction * rounds - 1e-9)  # rounds with a contact the lake may have
    if allowed < 0:
        return TeacherCheck(rounds, 0, 0, f"a clean fraction of {clean_fraction} needs more clean rounds than the "
                                          f"{rounds} sailed")
    completed = clean = 0
    for k in range(math.ceil(rounds / ROUNDS_PER_START)):
        todo = min(ROUNDS_PER_START, rounds - k * ROUNDS_PER_START)
        pose = random_start(course, world_config, np.random.default_rng([*starts_seed, k]))
        sail = Sail.start(course, world_config, pose, autopilot_config).run(todo, todo * MAX_FRAMES_PER_ROUND)
        completed += len(sail.rounds)
        clean += sum(contacts == 0 for _, contacts in sail.rounds)
        if len(sail.rounds) < todo:
            return TeacherCheck(rounds, completed, clean, f"start {k}: {len(sail.rounds)} of {todo} rounds "
                                                          f"completed in {todo * MAX_FRAMES_PER_ROUND} frames")
        if completed - clean > allowed:
            return TeacherCheck(rounds, completed, clean, f"{completed - clean} of the first {completed} rounds "
                                                          f"touched the shore (at most {allowed} of {rounds} may)")
    return TeacherCheck(rounds, completed, clean, "")


def sailable_lake(seed: int, world_config: WorldConfig | None = None, lake_config: LakeConfig | None = None,
                  rounds: int = 20, clean_fraction: float = 0.95, max_attempts: int = MAX_ATTEMPTS,
                  autopilot_config: AutopilotConfig | None = None) -> SailableLake:
    """The first draw of ``seed`` (attempt 0, 1, ...) that passes ``teacher_check``; UnsailableLakeError naming
    every draw's reason when none of ``max_attempts`` does."""
    if rounds < 1 or max_attempts < 1:
        raise ValueError(f"rounds ({rounds}) and max_attempts ({max_attempts}) must be at least 1")
    world_config = replace(world_config or WorldConfig(), seed=seed)
    rejected = []
    for attempt in range(max_attempts):
        course = draw_lake(seed, attempt, lake_config, world_config)
        check = teacher_check(course, world_config, (seed, attempt), rounds, clean_fraction, autopilot_config)
        if not check.reason:
            return SailableLake(course, seed, attempt, check.clean_fraction, tuple(rejected))
        rejected.append((attempt, check.reason))
    reasons = "; ".join(f"attempt {a}: {r}" for a, r in rejected)
    raise UnsailableLakeError(f"lake seed {seed}: the teacher sailed none of {max_attempts} draws cleanly "
                              f"({reasons})")
