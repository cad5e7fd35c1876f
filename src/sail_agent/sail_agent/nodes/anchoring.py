"""The agent's side of ``/<boat>/set_anchored`` (std_srvs/SetBool, served by the sim)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from rclpy.node import Node
from std_srvs.srv import SetBool


class Anchoring:
    """Requests each change of a boat's anchoring and calls back once every response has come."""

    def __init__(self, node: Node, boats: Sequence[str]):
        self._node = node
        self.boats = list(boats)
        self.clients = [node.create_client(SetBool, f"{boat}/set_anchored") for boat in self.boats]
        self._sent: list[bool | None] = [None] * len(self.boats)
        self.pending = 0
        self._then: Callable[[], None] | None = None

    def ready(self) -> bool:
        """Whether every boat's service is available."""
        return all(c.service_is_ready() for c in self.clients)

    def request(self, anchored: np.ndarray, then: Callable[[], None]) -> bool:
        """Request the boats whose anchoring differs from what was last acknowledged; True when requests went
        out (``then`` runs after the last response), False when there was nothing to send (``then`` not called).

        A boat whose service is not available, or whose request fails, is requested again next time."""
        requests = []
        for i, want in enumerate(bool(a) for a in anchored):
            if self._sent[i] == want:
                continue
            client = self.clients[i]
            if not client.service_is_ready():
                self._node.get_logger().warning(f"{client.srv_name} is not available; anchoring of {self.boats[i]} "
                                                "will be retried next frame", throttle_duration_sec=2.0)
                continue
            requests.append((i, want, client))
        if not requests:
            return False
        self.pending, self._then = len(requests), then
        for i, want, client in requests:
            future = client.call_async(SetBool.Request(data=want))
            future.add_done_callback(lambda f, i=i, want=want: self._on_response(f, i, want))
        return True

    def _on_response(self, future, i: int, want: bool) -> None:
        try:
            response = future.result()
            ok = response is not None and response.success
        except Exception as exc:  # any service failure means: retry next frame
            ok, response = False, exc
        if ok:
            self._sent[i] = want
        else:
            self._node.get_logger().warning(f"set_anchored({want}) for {self.boats[i]} failed: {response}")
        self.pending -= 1
        if self.pending == 0:
            then, self._then = self._then, None
            then()
