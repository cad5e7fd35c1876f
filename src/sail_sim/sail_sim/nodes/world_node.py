"""world_node (node ``sail_world``): a real boat's world description, without a simulation.

On the water nothing is simulated, yet every node configures from ``/world_description``. This node
publishes it latched, from sim_node's own world parameters (``WORLD_SPECS``: the boats, the course
file, YAML or GeoJSON with its datum, and every ``WorldConfig`` value) through the same
``world_parts`` and ``sail_sim.core.describe``, so for the same parameters it publishes what
sim_node publishes.
"""

from __future__ import annotations

import sys
from types import SimpleNamespace

from rclpy.node import Node
from sail_common.description import publish_world
from sail_common.params import declare
from sail_common.runtime import run

from sail_sim.core import describe
from sail_sim.nodes.sim_params import WORLD_SPECS, world_parts


class WorldNode(Node):
    """Publishes the world description its parameters select, once (latched), and nothing else."""

    def __init__(self, **kwargs):
        super().__init__("sail_world", **kwargs)
        p = declare(self, WORLD_SPECS, SimpleNamespace)
        config, course = world_parts(p)
        self.description = describe(config, course, p.boats)
        self._world_pub = publish_world(self, self.description)
        self.get_logger().info(f"world of boats {list(p.boats)} on {p.course_file or 'the default course'}")


def main(args=None):
    sys.exit(run(WorldNode, args))


if __name__ == "__main__":
    main()
