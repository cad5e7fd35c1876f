"""The environments' "rgb_array" frames: the course seen from above, north up, and each boat as a triangle.

Numpy only: the course is rasterised once (pixel centres tested with the referee's own ``Course``
geometry), each frame copies it and fills the boats' triangles. Water is blue, land sand, a target
pale green, a target some boat is sailing to bright green.
"""

from __future__ import annotations

import math

import numpy as np
from sail_sim.core import Course

WATER = (40, 90, 160)
LAND = (215, 200, 160)
TARGET = (150, 200, 150)
CURRENT_TARGET = (60, 180, 75)
BOATS = ((240, 240, 240), (230, 80, 60), (250, 200, 40), (160, 60, 200))  # by boat index, cyclically
BOAT_LENGTH_M = 6.0
BOAT_BEAM_M = 3.0


class CourseRaster:
    """An (H, W, 3) uint8 picture of a course at ``px_per_m`` pixels per metre, ``margin_m`` of land around it."""

    def __init__(self, course: Course, px_per_m: float = 3.0, margin_m: float = 5.0):
        self.px_per_m = px_per_m
        lo = course.boundary.min(axis=0) - margin_m
        hi = course.boundary.max(axis=0) + margin_m
        self.x0_m, self.y1_m = float(lo[0]), float(hi[1])  # the map point of pixel (0, 0)'s corner
        width = math.ceil((hi[0] - lo[0]) * px_per_m)
        height = math.ceil((hi[1] - lo[1]) * px_per_m)
        xs = self.x0_m + (np.arange(width) + 0.5) / px_per_m
        ys = self.y1_m - (np.arange(height) + 0.5) / px_per_m
        grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
        water = course.inside_area(grid).reshape(height, width)
        self.background = np.empty((height, width, 3), dtype=np.uint8)
        self.background[...] = LAND
        self.background[water] = WATER
        self.targets = [course.inside_target(i, grid).reshape(height, width) for i in range(len(course.targets))]
        for mask in self.targets:
            self.background[mask] = TARGET

    def frame(self, poses: np.ndarray, target_index: np.ndarray) -> np.ndarray:
        """The picture with the boats at ``poses`` (B, 3) and their current targets ``target_index`` (B,)."""
        image = self.background.copy()
        for i in np.unique(target_index):
            image[self.targets[int(i)]] = CURRENT_TARGET
        for b, (x, y, yaw) in enumerate(poses):
            self._fill_boat(image, float(x), float(y), float(yaw), BOATS[b % len(BOATS)])
        return image

    def _fill_boat(self, image: np.ndarray, x: float, y: float, yaw: float, colour) -> None:
        """Fill the triangle of a boat at (x, y) heading ``yaw``: bow ahead, stern corners abeam behind."""
        c, s = math.cos(yaw), math.sin(yaw)
        half_l, half_b = BOAT_LENGTH_M / 2.0, BOAT_BEAM_M / 2.0
        corners_m = np.array([[x + half_l * c, y + half_l * s],
                              [x - half_l * c - half_b * s, y - half_l * s + half_b * c],
                              [x - half_l * c + half_b * s, y - half_l * s - half_b * c]])
        cols = (corners_m[:, 0] - self.x0_m) * self.px_per_m
        rows = (self.y1_m - corners_m[:, 1]) * self.px_per_m
        r0, r1 = max(int(rows.min()), 0), min(int(rows.max()) + 1, image.shape[0])
        c0, c1 = max(int(cols.min()), 0), min(int(cols.max()) + 1, image.shape[1])
        if r0 >= r1 or c0 >= c1:
            return
        rr, cc = np.mgrid[r0:r1, c0:c1] + 0.5
        inside = np.ones(rr.shape, dtype=bool)
        sign = np.sign((cols[1] - cols[0]) * (rows[2] - rows[0]) - (rows[1] - rows[0]) * (cols[2] - cols[0]))
        for i in range(3):  # on the inner side of each edge
            j = (i + 1) % 3
            inside &= sign * ((cols[j] - cols[i]) * (rr - rows[i]) - (rows[j] - rows[i]) * (cc - cols[i])) >= 0
        image[r0:r1, c0:c1][inside] = colour
