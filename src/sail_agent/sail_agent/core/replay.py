"""A replay memory of transitions (s, a, r, s'): a ring of fixed capacity, float32 states, uniform samples."""

from __future__ import annotations

import numpy as np


class Replay:
    """The newest ``capacity`` transitions; ``sample`` draws with replacement, uniformly."""

    def __init__(self, capacity: int, state_size: int):
        if capacity < 1:
            raise ValueError(f"replay capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.state_size = state_size
        self._states = np.zeros((0, state_size), dtype=np.float32)
        self._next = np.zeros((0, state_size), dtype=np.float32)
        self._actions = np.zeros(0, dtype=np.int64)
        self._rewards = np.zeros(0)
        self.added = 0  # transitions ever added; the newest is at (added - 1) % capacity

    def __len__(self) -> int:
        return min(self.added, self.capacity)

    def _grow(self) -> None:
        """Arrays grow by doubling up to ``capacity``, so a short run does not hold a full ring."""
        size = min(self.capacity, max(1024, 2 * len(self._actions)))
        for name in ("_states", "_next", "_actions", "_rewards"):
            old = getattr(self, name)
            new = np.zeros((size, *old.shape[1:]), dtype=old.dtype)
            new[: len(old)] = old
            setattr(self, name, new)

    def add_one(self, state: np.ndarray, action: int, reward: float, next_state: np.ndarray) -> None:
        """Add one transition (s, a, r, s'); the oldest goes once ``capacity`` are held."""
        i = self.added % self.capacity
        if i >= len(self._actions):
            self._grow()
        self._states[i] = state
        self._actions[i] = action
        self._rewards[i] = reward
        self._next[i] = next_state
        self.added += 1

    def sample(self, rng: np.random.Generator, n: int, demo: bool):
        """n transitions drawn uniformly with replacement: (states, actions, rewards, next states, demo flags)."""
        idx = rng.integers(0, len(self), n)
        return (self._states[idx].astype(np.float64), self._actions[idx], self._rewards[idx],
                self._next[idx].astype(np.float64), np.full(n, demo))

    def state(self, prefix: str) -> dict[str, np.ndarray]:
        k = len(self)
        return {f"{prefix}_states": self._states[:k], f"{prefix}_next": self._next[:k],
                f"{prefix}_actions": self._actions[:k], f"{prefix}_rewards": self._rewards[:k],
                f"{prefix}_added": np.array([self.added])}

    def restore(self, arrays: dict[str, np.ndarray], prefix: str) -> None:
        self._states = np.array(arrays[f"{prefix}_states"], dtype=np.float32)
        self._next = np.array(arrays[f"{prefix}_next"], dtype=np.float32)
        self._actions = np.array(arrays[f"{prefix}_actions"], dtype=np.int64)
        self._rewards = np.array(arrays[f"{prefix}_rewards"], dtype=np.float64)
        self.added = int(arrays[f"{prefix}_added"][0])
