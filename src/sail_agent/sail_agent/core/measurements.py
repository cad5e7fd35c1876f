"""The paper's section-6 analysis: the S*_500 construction over two runs' partitions and Q-tables.

s* is the state of the small-m run with minimal action-selection entropy; S*_large
is the set of the large-m run's generators whose nearest small-m generator is s*
(they lie in the Voronoi cell of s*). The paper compares H(s*) with the entropies
of S*_large.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sail_agent.core.discretiser import Discretiser
from sail_agent.core.qlearning import entropy_bits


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
