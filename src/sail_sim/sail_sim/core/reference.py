"""A straightforward NumPy ray caster: every ray against every edge, one boat at a time.

It is the yardstick for the numba kernels: the tests check the kernels against it and the
benchmark reports the kernels' speed beside it.
"""

from __future__ import annotations

import numpy as np

VERTEX_TOLERANCE = 1e-12  # of an edge's length


def reference_ranges(x: float, y: float, yaw: float, polygon: np.ndarray, n_rays: int = 360) -> np.ndarray:
    """(n_rays,) ranges from (x, y) along rays yaw + j * 360 / n_rays deg to the polygon's outline, +inf on a miss."""
    theta = yaw + np.deg2rad(np.arange(n_rays) * (360.0 / n_rays))
    d = np.stack([np.cos(theta), np.sin(theta)], axis=1)[:, None, :]  # (R, 1, 2)
    a = polygon[None, :, :]  # (1, K, 2)
    e = (np.roll(polygon, -1, axis=0) - polygon)[None, :, :]
    q = a - np.array([x, y])
    denom = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]  # cross(d, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (q[..., 0] * e[..., 1] - q[..., 1] * e[..., 0]) / denom  # along the ray
        s = (q[..., 0] * d[..., 1] - q[..., 1] * d[..., 0]) / denom  # along the edge
    # The edge is closed: a ray through a vertex hits both edges there, which rounding must not undo.
    hit = (denom != 0) & (t >= 0) & (s >= -VERTEX_TOLERANCE) & (s <= 1 + VERTEX_TOLERANCE)
    return np.where(hit, t, np.inf).min(axis=1)


def reference_scans(pose: np.ndarray, boundary: np.ndarray, targets: list[np.ndarray],
                    target_index: np.ndarray, inside_target: np.ndarray,
                    n_rays: int = 360) -> tuple[np.ndarray, np.ndarray]:
    """Both scans of every boat, boat by boat: (B, n_rays) target and boundary ranges."""
    n = len(pose)
    target_ranges = np.empty((n, n_rays))
    boundary_ranges = np.empty((n, n_rays))
    for b in range(n):
        x, y, yaw = pose[b]
        boundary_ranges[b] = reference_ranges(x, y, yaw, boundary, n_rays)
        if inside_target[b]:
            target_ranges[b] = 0.0
        else:
            target_ranges[b] = reference_ranges(x, y, yaw, targets[target_index[b]], n_rays)
    return target_ranges, boundary_ranges
