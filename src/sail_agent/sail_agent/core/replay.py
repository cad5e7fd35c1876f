"""A replay memory of transitions (s, a, r, s'): a ring of fixed capacity, float32 states, uniform samples.

The ring's arrays are allocated at full capacity once (zeroed pages the kernel maps only when written,
so a short run does not hold a full ring) and never move, and its counter is an array: the learner's
per-frame kernel stores transitions through ``buffers`` without a Python call per row.
"""

from __future__ import annotations

import numba
import numpy as np


class Replay:
    """The newest ``capacity`` transitions; ``sample_into`` draws with replacement, uniformly."""

    def __init__(self, capacity: int, state_size: int):
        if capacity < 1:
            raise ValueError(f"replay capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.state_size = state_size
        self._states = np.zeros((capacity, state_size), dtype=np.float32)
        self._next = np.zeros((capacity, state_size), dtype=np.float32)
        self._actions = np.zeros(capacity, dtype=np.int64)
        self._rewards = np.zeros(capacity)
        self._count = np.array([0, capacity], dtype=np.int64)  # (transitions ever added, capacity)
        self.buffers = (self._states, self._next, self._actions, self._rewards, self._count)  # for ``store``

    @property
    def added(self) -> int:
        """Transitions ever added; the newest is at (added - 1) % capacity."""
        return int(self._count[0])

    def __len__(self) -> int:
        return min(self.added, self.capacity)

    def add_one(self, state: np.ndarray, action: int, reward: float, next_state: np.ndarray) -> None:
        """Add one transition (s, a, r, s'); the oldest goes once ``capacity`` are held."""
        store(self.buffers, state, action, reward, next_state)

    def sample_into(self, rng: np.random.Generator, out: tuple[np.ndarray, ...], start: int, n: int,
                    next_states: bool = True) -> None:
        """n transitions drawn uniformly with replacement into rows ``start:start + n`` of ``out`` = (states,
        actions, rewards, next states); without ``next_states`` those rows of out[3] are left as they are
        (each row read from a large memory is a cache miss: a loss without s' need not pay for it)."""
        gather(self.buffers, rng.random(n), out, start, next_states)

    def state(self, prefix: str) -> dict[str, np.ndarray]:
        k = len(self)
        return {f"{prefix}_states": self._states[:k], f"{prefix}_next": self._next[:k],
                f"{prefix}_actions": self._actions[:k], f"{prefix}_rewards": self._rewards[:k],
                f"{prefix}_added": np.array([self.added])}

    def restore(self, arrays: dict[str, np.ndarray], prefix: str) -> None:
        k = len(arrays[f"{prefix}_actions"])
        if k > self.capacity:
            raise ValueError(f"{prefix}: {k} transitions do not fit a replay of capacity {self.capacity}")
        self._states[:k] = arrays[f"{prefix}_states"]
        self._next[:k] = arrays[f"{prefix}_next"]
        self._actions[:k] = arrays[f"{prefix}_actions"]
        self._rewards[:k] = arrays[f"{prefix}_rewards"]
        self._count[0] = int(arrays[f"{prefix}_added"][0])


@numba.njit(cache=True)
def store(buffers, state, action, reward, next_state):
    """Write (s, a, r, s') at the ring's next row and advance its counter."""
    states, nexts, actions, rewards, count = buffers
    i = count[0] % count[1]
    states[i] = state
    nexts[i] = next_state
    actions[i] = action
    rewards[i] = reward
    count[0] += 1


@numba.njit(cache=True)
def gather(buffers, uniforms, out, start, next_states):
    """The rows floor(u * len) of the ring, u in ``uniforms`` ([0, 1)), into rows ``start:`` of ``out`` =
    (states, actions, rewards, next states)."""
    states, nexts, actions, rewards, count = buffers
    held = min(count[0], count[1])
    out_states, out_actions, out_rewards, out_next = out
    for k in range(uniforms.shape[0]):
        j, row = min(int(uniforms[k] * held), held - 1), start + k
        for c in range(states.shape[1]):
            out_states[row, c] = states[j, c]
        if next_states:
            for c in range(states.shape[1]):
                out_next[row, c] = nexts[j, c]
        out_actions[row] = actions[j]
        out_rewards[row] = rewards[j]
