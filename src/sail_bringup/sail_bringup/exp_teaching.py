"""What the headless trainer adds to the paper's teaching for learners that learn from demonstrations.

- ``make_takeover``: the teacher's supervision of the robots (sail_teleop ``Takeover``): while its own boat is
  anchored it takes over a robot in trouble and sails it clear, and those frames are demonstrations.
- ``Restarts``: while the robots learn (TEACH and ANCHOR), a robot that has sailed ``restart_every_rounds``
  rounds since its last start is put back at a varied start (its course start moved within
  ``evaluate_start_jitter_m`` and turned within ``evaluate_heading_jitter_deg``, as the evaluation starts
  it), so that the legs from the starts are sailed, and taught, again and again, not once. A robot the
  teacher sails is not moved. The starts are drawn from a Generator of their own (seeded by the run's seed),
  so the agent's and the world's draws stay those of the run without restarts.
"""

from __future__ import annotations

import numpy as np
from sail_agent.core import Phase
from sail_sim.core.starts import jittered_start

RESTART_SEED_WORD = 0x5EA7  # the restarts' Generator: PCG64([seed, RESTART_SEED_WORD])
LEARNING_PHASES = (Phase.TEACH, Phase.ANCHOR)


def make_takeover(config, course, world_config=None):
    """The teacher's supervision of every robot (sail_teleop core), in ``world_config`` (default: the config's)."""
    from sail_teleop.core.takeover import Takeover

    t = config.trainer
    robots = [b for b, name in enumerate(t.boats) if name not in t.teacher_boats]
    return Takeover(course, config.world if world_config is None else world_config, robots, config.teacher)


class Restarts:
    """Puts robots back at varied starts every ``restart_every_rounds`` rounds (see the module docstring)."""

    def __init__(self, config, course):
        t = config.trainer
        self.every = t.restart_every_rounds
        self.course = course
        self.jitter = (t.evaluate_start_jitter_m, t.evaluate_heading_jitter_deg)
        self.robots = np.array([name not in t.teacher_boats for name in t.boats])
        self.rng = np.random.Generator(np.random.PCG64([config.agent.seed, RESTART_SEED_WORD]))
        self.rounds = np.zeros(len(t.boats), dtype=np.int64)  # rounds since each boat's last start
        self.restarts = 0

    def after_rounds(self, world, round_complete: np.ndarray, phase: Phase, takeover) -> None:
        """Count the frame's completed rounds; put back the robots due for a start."""
        self.rounds += round_complete
        if phase not in LEARNING_PHASES:
            return
        for b in np.flatnonzero(round_complete & self.robots & (self.rounds >= self.every)):
            if takeover is not None and takeover.in_control == b:
                continue
            start = self.course.starts[b % len(self.course.starts)]
            world.place_boat(int(b), *jittered_start(self.course, start, *self.jitter, self.rng))
            self.rounds[b] = 0
            self.restarts += 1
            if takeover is not None:
                takeover.restarted(int(b))

    def state(self) -> dict:
        return {"rng": self.rng.bit_generator.state, "rounds": self.rounds.tolist(), "restarts": self.restarts}

    def restore(self, state: dict) -> None:
        """Undo ``state()``; the caller has checked the values."""
        self.rng.bit_generator.state = state["rng"]
        self.rounds[:] = state["rounds"]
        self.restarts = int(state["restarts"])
