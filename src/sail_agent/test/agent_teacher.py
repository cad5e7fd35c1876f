"""A minimal scripted teacher for the agent's tests (the full tacking Autopilot lives in sail_teleop).

It steers for the centre of the current target; when that lies within
``no_go_deg`` of the direction the wind blows from it beats on a tack ``tack_deg``
off the wind and tacks (turns through the wind, the short way) when it is
``lane_half_width_m`` north or south of the target's centre; ``gybe=True`` turns
the long way instead. It sees only what a boat observes (pose, target index, true
wind). On the default course with an 8 m/s wind it sails a round in about 1,300 to 2,000 frames
without touching the boundary or stalling.
"""

from __future__ import annotations

import math

import numpy as np
from sail_agent.core import STRAIGHT, TURN_LEFT, TURN_RIGHT


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class TackingTeacher:
    def __init__(self, course, no_go_deg: float = 45.0, tack_deg: float = 50.0, lane_half_width_m: float = 15.0,
                 gybe: bool = False):
        self.gybe = gybe
        self.centres = [np.mean(np.asarray(t), axis=0) for t in course.targets]
        self.no_go = math.radians(no_go_deg)
        self.tack = math.radians(tack_deg)
        self.lane = lane_half_width_m
        self.side = -1.0

    def act(self, pose, target_index: int, true_wind_map) -> int:
        x, y, yaw = pose
        cx, cy = self.centres[target_index]
        wind_from = math.atan2(-true_wind_map[1], -true_wind_map[0])
        bearing = math.atan2(cy - y, cx - x)
        if abs(_wrap(bearing - wind_from)) < self.no_go:
            # Beating: tack when the boat is lane_half_width_m north or south of the target's centre.
            across = y - cy
            if across > self.lane:
                self.side = -1.0
            elif across < -self.lane:
                self.side = 1.0
            heading = wind_from + self.side * self.tack
        else:
            heading = bearing
        error = _wrap(heading - yaw)
        if abs(error) < math.radians(1.0):
            return STRAIGHT
        if not self.gybe:
            return TURN_LEFT if error > 0.0 else TURN_RIGHT
        # Turn the way that does not swing the bow through the wind.
        to_wind = _wrap(wind_from - yaw)
        through_wind = (0.0 < to_wind < error) or (error < to_wind < 0.0)
        left = (error > 0.0) != through_wind
        return TURN_LEFT if left else TURN_RIGHT
