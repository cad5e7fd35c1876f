"""The learning half of a frame: each phase's roles, the boats' pending transitions, Q updates and choices."""

from __future__ import annotations

import numpy as np

from sail_agent.core.actions import STRAIGHT
from sail_agent.core.config import AgentConfig, Phase
from sail_agent.core.discretiser import Discretiser, cells_from_dots
from sail_agent.core.kernels import (
    ACTION,
    CELL,
    HAS_PARTITION,
    HAS_PREV,
    IS_TEACHER,
    MEMORY_ROWS,
    PREV_ACTION,
    PREV_CELL,
    learn_and_act,
)
from sail_agent.core.qlearning import QLearner


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=np.bool_)
    a.setflags(write=False)
    return a


def roles_by_phase(is_teacher: np.ndarray) -> dict[Phase, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per phase the (B,) bool rows (learns, acts, anchored) of the table in SharedAgent's docstring."""
    robot = ~is_teacher
    none = np.zeros_like(is_teacher)
    table = {
        Phase.RECORD: (none, none, robot),
        Phase.TEACH: (np.ones_like(is_teacher), robot, none),
        Phase.ANCHOR: (robot, robot, is_teacher),
        Phase.DONE: (none, robot, none),
        Phase.EVALUATE: (none, robot, none),
    }
    return {phase: tuple(_frozen(a) for a in rows) for phase, rows in table.items()}


class LearnerStep:
    """Updates Q for the transitions a frame finishes and picks the robots' next actions (steps 4 and 5)."""

    def __init__(self, config: AgentConfig, is_teacher: np.ndarray, state_size: int, q: np.ndarray | None = None):
        n = len(is_teacher)
        self._state_size = state_size
        self.is_teacher = np.asarray(is_teacher, dtype=np.bool_)
        self.learner = QLearner(config.m, config.alpha, config.gamma, config.epsilon, config.beta, q)
        self._roles = roles_by_phase(self.is_teacher)
        self._role_pairs: dict[tuple[Phase, Phase], np.ndarray] = {}
        self.memory = np.zeros((MEMORY_ROWS, n), dtype=np.int64)
        self.memory[PREV_ACTION] = STRAIGHT
        self.memory[ACTION] = STRAIGHT
        # Live row views: the kernel writes them, checkpoints read and restore them.
        self.actions, self.prev_cell, self.prev_action = self.memory[ACTION], self.memory[PREV_CELL], \
            self.memory[PREV_ACTION]
        self._cells = self.memory[CELL]
        self._settings = np.array([config.alpha, config.gamma, config.epsilon, config.beta,
                                   float(config.evaluate), 0.0])
        self._uniforms = np.zeros((n, 2), dtype=np.float64)
        self.discretiser: Discretiser | None = None
        self._dots = np.zeros((n, 1))

    @property
    def has_prev(self) -> np.ndarray:
        """(B,) bool: which boats have a transition pending (updated at the next frame)."""
        return self.memory[HAS_PREV].astype(bool)

    @has_prev.setter
    def has_prev(self, value) -> None:
        self.memory[HAS_PREV] = value

    def anchored(self, phase: Phase) -> np.ndarray:
        """(B,) read-only: the boats anchored in ``phase``."""
        return self._roles[phase][2]

    def set_partition(self, discretiser: Discretiser | None) -> None:
        """Use ``discretiser`` from now on (None: no partition yet, no updates, robots go straight)."""
        self.discretiser = discretiser
        self._settings[HAS_PARTITION] = float(discretiser is not None)
        if discretiser is not None:
            self._dots = np.zeros((len(self.is_teacher), discretiser.m))

    @property
    def q(self) -> np.ndarray:
        return self.learner.q

    def state(self) -> dict[str, np.ndarray]:
        """Every array of this learner, for a checkpoint."""
        g = self.discretiser.generators if self.discretiser is not None else np.zeros((0, self._state_size))
        return {"q": self.learner.q, "generators": g, "actions": self.actions, "prev_cell": self.prev_cell,
                "prev_action": self.prev_action, "has_prev": self.has_prev}

    def restore(self, arrays: dict[str, np.ndarray]) -> None:
        """The pending transitions and choices of a checkpoint (Q and the partition come with the constructor)."""
        for name in ("actions", "prev_cell", "prev_action"):
            getattr(self, name)[:] = arrays[name]
        self.has_prev = arrays["has_prev"]

    def step(self, states, rewards, applied, present, phases: tuple[Phase, Phase], rng: np.random.Generator,
             taught: np.ndarray | None = None):
        """The frame that moved from ``phases[0]`` to ``phases[1]``: draw 2 uniforms per boat, update, choose.
        A ``taught`` robot's transition is the teacher's this frame (its applied action, which it keeps).

        Returns the live (B,) actions."""
        roles = self._role_pairs.get(phases)
        if roles is None:
            old, new = self._roles[phases[0]], self._roles[phases[1]]
            roles = self._role_pairs[phases] = np.array([self.is_teacher, old[0], new[1], new[0]], dtype=np.bool_)
        if taught is not None:
            roles = roles.copy()
            roles[IS_TEACHER] |= taught
        rng.random(out=self._uniforms)
        if self.discretiser is not None:
            np.matmul(states, self.discretiser.generators_t, out=self._dots)
            cells_from_dots(self._dots, self.discretiser.generator_norms, self._cells)
        learn_and_act(self.learner.q, self._settings, rewards, applied, present, roles, self.memory, self._uniforms)
        return self.actions
