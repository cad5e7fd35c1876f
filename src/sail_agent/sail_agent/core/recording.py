"""The teacher states recorded while the schedule records: the distinct ones, in the order seen."""

from __future__ import annotations

import numpy as np


class Recording:
    """Distinct recorded states (a stalled teacher repeats its state, so m of them suffice)."""

    def __init__(self, state_size: int):
        self.state_size = state_size
        self._rows: list[np.ndarray] = []
        self._keys: set[bytes] = set()

    def __len__(self) -> int:
        return len(self._rows)

    @property
    def states(self) -> np.ndarray:
        """(N, D) the states recorded so far."""
        return np.asarray(self._rows).reshape(-1, self.state_size)

    def add(self, states: np.ndarray, present: np.ndarray, boats: np.ndarray) -> None:
        """Record ``states[b]`` of each present boat b of ``boats`` not recorded before."""
        for b in boats:
            if present[b]:
                key = states[b].tobytes()
                if key not in self._keys:
                    self._keys.add(key)
                    self._rows.append(states[b].copy())

    def restore(self, rows: np.ndarray) -> None:
        """Replace the recording by ``rows`` (N, D)."""
        self._rows = [row.copy() for row in rows]
        self._keys = {row.tobytes() for row in self._rows}

    def clear(self) -> None:
        self._rows, self._keys = [], set()
