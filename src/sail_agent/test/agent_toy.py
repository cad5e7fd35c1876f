"""A small deterministic stand-in world for the agent's unit tests (the real sim is used elsewhere).

Each boat moves on a ring; its action turns it (+1, 0, -1 steps of 0.05 rad), its
state is a smooth 72-value function of its angle plus a little seeded noise, and a
boat that passes angle 0 or pi "enters a target" and gets +1000 (else -1), so the
teacher's rounds are counted from rewards exactly as with the real sim. Anchored
boats do not move and get 0.

``PAPER_WORLD`` is the description of sail_sim's default world (40 frames/s, target reward
1000, two targets a round), which the toy world follows; ``in_paper_world(config)`` sets a
config's world values from it. ``ManualClock`` and ``stamp`` serve the frame-pairing tests: an
injected clock the test moves, and frame k's stamp at 40 frames/s.
"""

from __future__ import annotations

import numpy as np
from sail_agent.core import STRAIGHT, AgentConfig
from sail_common.clock import frame_stamp, stamp_ns
from sail_sim.core import WorldConfig, default_course, describe

PAPER_WORLD = describe(WorldConfig(), default_course(), ("teacher", "robot1", "robot2"))


class ManualClock:
    """A clock that says ``now`` (seconds), which the test sets."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def stamp(k: int) -> int:
    """Frame k's stamp (integer ns) at 40 frames/s."""
    return stamp_ns(frame_stamp(k, 40.0))


def in_paper_world(config: AgentConfig) -> AgentConfig:
    """``config`` with the paper world's turn rate, target reward and targets per round."""
    return config.in_world(PAPER_WORLD)


class RingWorld:
    def __init__(self, n_boats: int, state_size: int = 72, seed: int = 7, teacher_speed: float = 0.08):
        self.rng = np.random.default_rng(seed)
        self.n = n_boats
        self.angle = np.linspace(0.1, 0.3, n_boats)
        self.speed = np.full(n_boats, 0.03)
        self.speed[0] = teacher_speed
        self.frequencies = np.arange(1, state_size + 1) / 12.0
        self.anchored = np.zeros(n_boats, dtype=bool)
        self.reward = np.zeros(n_boats)
        self.applied = np.full(n_boats, STRAIGHT, dtype=np.int64)

    def states(self) -> np.ndarray:
        x = np.cos(np.outer(self.angle, self.frequencies))
        return x + 0.01 * self.rng.standard_normal(x.shape)

    def teacher_action(self) -> int:
        return int(self.rng.integers(0, 3))

    def step(self, actions: np.ndarray) -> None:
        before = np.floor(self.angle / np.pi)
        moving = ~self.anchored
        self.angle = self.angle + moving * (self.speed + 0.05 * (1 - actions))
        crossed = (np.floor(self.angle / np.pi) != before) & moving
        self.reward = np.where(crossed, 1000.0, -1.0) * moving
        self.applied = np.asarray(actions, dtype=np.int64).copy()


def run(agent, world: RingWorld, frames: int, changes: list | None = None) -> None:
    """The headless loop of docs/ARCHITECTURE.md on the toy world: step, anchor, act."""
    for _ in range(frames):
        decision = agent.step(world.states(), world.reward, world.applied)
        if changes is not None and decision.phase_change is not None:
            changes.append(decision.phase_change)
        world.anchored = decision.anchored.copy()
        actions = decision.actions.copy()
        actions[agent.is_teacher] = world.teacher_action()
        world.step(actions)


def mean_squared_distance(partition, states: np.ndarray) -> float:
    """Mean squared Euclidean distance of ``states`` to their nearest generator (within-cell spread)."""
    return float(np.mean(np.sum((states - partition.generators[partition.nearest(states)]) ** 2, axis=1)))
