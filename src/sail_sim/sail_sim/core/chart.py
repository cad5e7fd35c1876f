"""The course as a boat's range sensors see it, from any pose: the sim's own ray casting.

``Chart.ranges(x, y, yaw, target_index)`` runs ``kernels.observe_kernel``, the kernel of
``World.observe``, for one boat placed at that pose: the exact range along each of the world's
rays to the target area ``target_index`` (0 on every ray inside it) and to the boundary, +inf on
a miss. ``chart_ranger_node`` makes a boat's scans with it from its odometry.
"""

from __future__ import annotations

import numpy as np

from sail_sim.core import kernels
from sail_sim.core.course import Course


class Chart:
    """Exact range scans of ``course`` along ``n_rays`` rays (ray j at j * 360 / n_rays deg CCW from the bow)."""

    def __init__(self, course: Course, n_rays: int):
        self.course = course
        self.n_rays = int(n_rays)
        self._polygons, self._offsets = course.packed_polygons
        self._rays = kernels.ray_directions(self.n_rays)
        self._state = np.zeros((1, kernels.N_STATE))
        self._istate = np.zeros((1, kernels.N_ISTATE), dtype=np.int64)
        self._no_wind = np.zeros(2)
        self._apparent = np.empty((1, 2))

    def ranges(self, x: float, y: float, yaw: float, target_index: int) -> np.ndarray:
        """(2, n_rays) float64, a fresh array: [0] the ranges to target ``target_index``, [1] to the boundary."""
        if not 0 <= target_index < len(self.course.targets):
            raise IndexError(f"target index {target_index} out of range 0..{len(self.course.targets) - 1}")
        self._state[0, kernels.S_X] = x
        self._state[0, kernels.S_Y] = y
        self._state[0, kernels.S_YAW] = yaw
        self._istate[0, kernels.I_TARGET] = target_index
        out = np.empty((2, 1, self.n_rays))
        kernels.observe_kernel(self._state, self._istate, self._polygons, self._offsets, self._no_wind, self._rays,
                               out, self._apparent)
        return out[:, 0]
