"""Starts moved off a course's own: the evaluation's varied starts and the environments' jittered ones."""

from __future__ import annotations

import math

import numpy as np

from sail_sim.core.course import MIN_START_CLEARANCE_M, Course

START_ATTEMPTS = 1000  # draws of a moved start before keeping the course's own


def jittered_start(course: Course, pose, radius_m: float, heading_deg: float, rng: np.random.Generator) -> np.ndarray:
    """``pose`` (x m, y m, yaw rad) moved uniformly within a disc of ``radius_m`` and turned uniformly within
    +- ``heading_deg``: the first draw inside the area, at least MIN_START_CLEARANCE_M from the boundary and
    outside every target; the pose itself if none of START_ATTEMPTS draws is. Three uniforms a draw, in the
    order radius, angle, heading."""
    x0, y0, yaw0 = (float(v) for v in pose)
    for _ in range(START_ATTEMPTS):
        r = radius_m * math.sqrt(rng.random())
        a = 2.0 * math.pi * rng.random()
        xy = np.array([[x0 + r * math.cos(a), y0 + r * math.sin(a)]])
        yaw = yaw0 + math.radians(heading_deg) * (2.0 * rng.random() - 1.0)
        if (course.inside_area(xy)[0] and course.distance_to_boundary(xy)[0] >= MIN_START_CLEARANCE_M
                and not any(course.inside_target(i, xy)[0] for i in range(len(course.targets)))):
            return np.array([xy[0, 0], xy[0, 1], yaw])
    return np.array([x0, y0, yaw0])
