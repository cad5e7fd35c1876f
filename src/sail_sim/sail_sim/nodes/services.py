"""The sim's services: each boat's anchoring (``<boat>/set_anchored``, its state latched on
``<boat>/anchored`` and published on every change, so a client sees changes made by others) and
``~/reset`` (every boat back to its start)."""

from __future__ import annotations

from rclpy.node import Node
from sail_common.qos import LATCHED, SERVICE
from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger

from sail_sim.core import World


class WorldServices:
    """Anchoring and reset of ``world``'s boats, named ``boats``, served by ``node``."""

    def __init__(self, node: Node, world: World, boats: list):
        self._world = world
        self._boats = boats
        self._anchored_pubs = [node.create_publisher(Bool, f"{b}/anchored", LATCHED) for b in boats]
        for i, b in enumerate(boats):
            node.create_service(SetBool, f"{b}/set_anchored", lambda req, res, i=i: self._on_anchor(i, req, res),
                                qos_profile=SERVICE)
            self._anchored_pubs[i].publish(Bool(data=bool(world.anchored[i])))
        node.create_service(Trigger, "~/reset", self._on_reset, qos_profile=SERVICE)

    def _on_anchor(self, i: int, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        changed = bool(self._world.anchored[i]) != bool(request.data)
        self._world.set_anchored(i, bool(request.data))
        if changed:
            self._anchored_pubs[i].publish(Bool(data=bool(request.data)))
        response.success = True
        response.message = f"{self._boats[i]} {'anchored' if request.data else 'released'}"
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._world.reset_boats([True] * self._world.n_boats)
        response.success = True
        response.message = f"every boat back to its start at frame {self._world.frame}"
        return response
