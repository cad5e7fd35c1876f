"""Voronoi partition of the continuous state space: m generators, nearest one in Euclidean distance.

Generators come from states recorded while the teacher sails, either picked
uniformly at random without replacement among the distinct recorded states (the
paper's rule) or as k-means centroids (scipy's ``kmeans2`` with k-means++
seeding from the agent's Generator; the paper's future work). The lookup is
brute force, which is right at 72 dimensions: with ``||x - g||^2 = ||x||^2 -
2 x.g + ||g||^2`` the nearest generator minimises ``||g||^2 - 2 x.g``, one small
matrix product against the transposed generators plus precomputed norms.
"""

from __future__ import annotations

import warnings

import numba
import numpy as np
from scipy.cluster.vq import kmeans2

from sail_agent.core.config import DISCRETISERS


class PartitionError(ValueError):
    """The recorded states cannot give the requested partition (e.g. fewer distinct states than m)."""


@numba.njit(cache=True)
def cells_from_dots(dots, generator_norms, cells):
    """Write into ``cells`` (B,) the argmin over j of ``||g_j||^2 - 2 dots[b, j]``, i.e. the nearest generator.

    ``dots`` (B, m) holds x_b . g_j (numpy's matmul into a preallocated buffer is the
    fastest way to get it here). Ties go to the lowest index; NaN rows fall to cell 0.
    The generators are searched as four interleaved sequences (j mod 4), each keeping its first
    least value, then the four compared (least value, then lowest index) and the last m mod 4
    added: the same cell as one pass in order, with four independent comparison chains.
    """
    n_boats, m = dots.shape
    whole = m - m % 4
    for b in range(n_boats):
        row = dots[b]
        b0 = b1 = b2 = b3 = np.inf
        i0 = i1 = i2 = i3 = 0
        for j in range(0, whole, 4):
            v0 = generator_norms[j] - 2.0 * row[j]
            v1 = generator_norms[j + 1] - 2.0 * row[j + 1]
            v2 = generator_norms[j + 2] - 2.0 * row[j + 2]
            v3 = generator_norms[j + 3] - 2.0 * row[j + 3]
            if v0 < b0:
                b0, i0 = v0, j
            if v1 < b1:
                b1, i1 = v1, j + 1
            if v2 < b2:
                b2, i2 = v2, j + 2
            if v3 < b3:
                b3, i3 = v3, j + 3
        best = np.inf
        best_index = 0
        for v, i in ((b0, i0), (b1, i1), (b2, i2), (b3, i3)):
            if v < best or (v == best and v < np.inf and i < best_index):
                best, best_index = v, i
        for j in range(whole, m):
            v = generator_norms[j] - 2.0 * row[j]
            if v < best:
                best, best_index = v, j
        cells[b] = best_index
    return cells


class Discretiser:
    """Maps states (B, D) to the index of their nearest generator, batched over boats."""

    def __init__(self, generators: np.ndarray):
        g = np.array(generators, dtype=np.float64, order="C", copy=True)
        if g.ndim != 2 or g.shape[0] < 1 or g.shape[1] < 1:
            raise PartitionError(f"generators must be a non-empty (m, D) array, got shape {g.shape}")
        if not np.all(np.isfinite(g)):
            raise PartitionError("generators must be finite")
        g.setflags(write=False)
        self.generators = g
        self.generators_t = np.ascontiguousarray(g.T)
        self.generator_norms = np.einsum("ij,ij->i", g, g)
        self._dots: dict[int, np.ndarray] = {}

    @property
    def m(self) -> int:
        """Number of generators (discrete states)."""
        return self.generators.shape[0]

    @property
    def state_size(self) -> int:
        """Dimension D of the state vectors."""
        return self.generators.shape[1]

    def _scratch(self, n_boats: int) -> np.ndarray:
        """A reusable (n_boats, m) buffer for the distance products."""
        buf = self._dots.get(n_boats)
        if buf is None:
            buf = self._dots[n_boats] = np.empty((n_boats, self.m), dtype=np.float64)
        return buf

    def nearest(self, states: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Index (B,) int64 of the nearest generator of each row of ``states`` (B, D)."""
        x = np.ascontiguousarray(states, dtype=np.float64)
        if x.ndim == 1:
            x = x[None, :]
        if x.shape[1] != self.state_size:
            raise ValueError(f"states have {x.shape[1]} values, the partition expects {self.state_size}")
        cells = np.empty(x.shape[0], dtype=np.int64) if out is None else out
        dots = np.matmul(x, self.generators_t, out=self._scratch(x.shape[0]))
        return cells_from_dots(dots, self.generator_norms, cells)

    @classmethod
    def from_recorded(
        cls, recorded: np.ndarray, m: int, method: str, rng: np.random.Generator, kmeans_iterations: int = 20
    ) -> Discretiser:
        """Build the partition from recorded states (N, D) by ``method`` ('random' or 'kmeans').

        Only distinct recorded states count (a stalled boat repeats its state).
        Raises PartitionError when there are fewer than m of them.
        """
        if method not in DISCRETISERS:
            raise PartitionError(f"unknown discretiser {method!r}; expected one of {DISCRETISERS}")
        data = np.asarray(recorded, dtype=np.float64)
        if data.ndim != 2:
            raise PartitionError(f"recorded states must be (N, D), got shape {data.shape}")
        # np.unique sorts; keep first occurrences in recording order so the draw is order-defined.
        _, first = np.unique(data, axis=0, return_index=True)
        distinct = data[np.sort(first)]
        if distinct.shape[0] < m:
            raise PartitionError(
                f"only {distinct.shape[0]} distinct recorded states for m = {m} generators; record longer or lower m"
            )
        if method == "random":
            picks = rng.choice(distinct.shape[0], size=m, replace=False)
            return cls(distinct[picks])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # kmeans2 warns on an empty cluster and keeps its centroid
            centroids, _ = kmeans2(distinct, m, iter=kmeans_iterations, minit="++", seed=rng)
        return cls(centroids)
