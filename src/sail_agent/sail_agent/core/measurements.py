"""The paper's measurements: the summed reward per window, and the S*_500 construction of section 6.

Over two runs' partitions and Q-tables, s* is the state of the small-m run with minimal
action-selection entropy; S*_large is the set of the large-m run's generators whose nearest
small-m generator is s* (they lie in the Voronoi cell of s*). The paper compares H(s*) with
the entropies of S*_large.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sail_agent.core.discretiser import Discretiser
from sail_agent.core.qlearning import entropy_bits


@dataclass(frozen=True)
class Measurements:
    """The paper's measurements so far."""

    summed_reward: np.ndarray      # (n, 2): step at the window's end, summed reward of all boats in it
    entropy_bits: np.ndarray | None  # (m,) H(s) per state, None before the partition exists


class SummedReward:
    """The summed reward of all boats per window of ``every_steps`` frames."""

    def __init__(self, every_steps: int):
        self.every_steps = every_steps
        self.rows: list[tuple[int, float]] = []
        self.window_sum = 0.0

    @property
    def array(self) -> np.ndarray:
        """(n, 2) rows (step at the window's end, sum)."""
        return np.array(self.rows, dtype=np.float64).reshape(-1, 2)

    def add(self, step: int, frame_sum: float) -> tuple[int, float] | None:
        """Add frame ``step``'s summed reward; the closed window's row when this frame closes one."""
        self.window_sum += frame_sum
        if step % self.every_steps:
            return None
        row = (step, self.window_sum)
        self.rows.append(row)
        self.window_sum = 0.0
        return row

    def restore(self, rows: np.ndarray, window_sum: float) -> None:
        self.rows = [(int(s), float(v)) for s, v in rows]
        self.window_sum = float(window_sum)


@dataclass(frozen=True)
class SStar:
    """Result of the construction."""

    s_star: int                    # index of s* among the small run's states
    s_star_entropy_bits: float     # H(s*)
    members: np.ndarray            # indices of S*_large among the large run's states
    member_entropy_bits: np.ndarray  # H(s) of each member


def s_star_construction(small_generators: np.ndarray, small_q: np.ndarray, large_generators: np.ndarray,
                        large_q: np.ndarray, beta: float) -> SStar:
    """Find s* (minimal entropy in the small run) and the large run's states in its Voronoi cell."""
    small_entropy = entropy_bits(small_q, beta)
    s_star = int(np.argmin(small_entropy))
    owner = Discretiser(small_generators).nearest(np.asarray(large_generators, dtype=np.float64))
    members = np.flatnonzero(owner == s_star)
    return SStar(s_star, float(small_entropy[s_star]), members, entropy_bits(np.asarray(large_q)[members], beta))
