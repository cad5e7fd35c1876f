"""One boat's range scans from its pose on the course chart: what the sim's scans are, made without the sim.

``ChartRanger(description)`` casts with ``sail_sim.core.Chart``, the sim's ray kernel, on the course
the world description carries, along the world's rays. The scan to the target aims at the current
target, which the referee decides: the first target at the start, and after a reward at or above the
world's ``reward_target`` (an entry into the current target, the world's own mark of one) the next
target. The referee's rewards are thus the one record of which target is current, and the scans of a
frame are cast once its reward is known.
"""

from __future__ import annotations

import numpy as np
from sail_common.world import WorldDescription
from sail_sim.core import Chart, world_of


class ChartRanger:
    """The sim's two scans of one boat, from its pose and the referee's rewards."""

    def __init__(self, world: WorldDescription):
        _config, course = world_of(world)
        self.chart = Chart(course, world.n_rays)
        self.reward_target = world.reward_target
        self.n_targets = world.targets_per_round
        self.target_index = 0

    def reset(self) -> None:
        """A new world: the first target is current."""
        self.target_index = 0

    def follow(self, reward: float) -> None:
        """The referee's reward of the next frame: an entry into the current target makes the next one current."""
        if reward >= self.reward_target:
            self.target_index = (self.target_index + 1) % self.n_targets

    def scans(self, x: float, y: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """The float32 ranges (n_rays,) from the pose (m, m, rad in map) to the current target and to the
        boundary, as sim_node publishes them (its float64 ranges rounded once)."""
        ranges = self.chart.ranges(x, y, yaw, self.target_index).astype(np.float32)
        return ranges[0], ranges[1]
