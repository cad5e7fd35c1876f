"""The agent's side of each boat's anchoring: the sim's ``/<boat>/set_anchored`` (std_srvs/SetBool) and its
report ``/<boat>/anchored`` (std_msgs/Bool, latched, published on every change).

- A call without a reply within ``timeout_s`` of steady-clock time is given up (its reply, should it still
  come, is ignored), counted and logged, and sent again, up to ``retries`` times; after that the frame goes on
  without it and the next frame asks again. A lost reply thus costs time, never the agent's frames.
- A report that differs from what the sim last acknowledged to the agent, while no call of the agent's for
  that boat is in flight, is a change made by another node: counted, logged, and the next frame sends the
  schedule's wish again. A report heard while a call is in flight is judged when its reply comes (the newest
  such report against the state just acknowledged).
- A world without anchoring (a real boat's: ``enabled`` False) has neither: its boats always sail, and a
  schedule's wish to anchor one is counted and warned about (throttled), never sent.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import time

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from sail_common.faults import FaultCounter
from sail_common.qos import LATCHED, SERVICE
from std_msgs.msg import Bool
from std_srvs.srv import SetBool

LOST_REPLY = "no reply within service_timeout_s"
OUTSIDE_CHANGE = "changed from outside the agent"
NO_ANCHORING = "anchoring wanted in a world without anchoring"


@dataclass
class _Call:
    """One set_anchored request in flight."""

    want: bool
    future: Future
    deadline: float  # time.monotonic()
    attempt: int  # 1 for the first send


class Anchoring:
    """Requests each change of a boat's anchoring, calls back once every call is answered or given up, and
    notices anchoring changed by others."""

    def __init__(self, node: Node, boats: Sequence[str], faults: FaultCounter, timeout_s: float, retries: int,
                 enabled: bool = True):
        self._node, self._faults = node, faults
        self.boats = list(boats)
        self.timeout_s, self.retries = timeout_s, retries
        served = self.boats if enabled else []
        self.clients = [node.create_client(SetBool, f"{b}/set_anchored", qos_profile=SERVICE) for b in served]
        self.reports = [node.create_subscription(Bool, f"{b}/anchored", lambda m, i=i: self._on_report(i, m.data),
                                                 LATCHED) for i, b in enumerate(served)]
        # the sim's anchoring as acknowledged/reported; a world without anchoring never anchors a boat
        self._known: list[bool | None] = [None if enabled else False] * len(self.boats)
        self._calls: dict[int, _Call] = {}
        self._heard: dict[int, bool] = {}  # the newest report of a boat whose call is in flight
        self._then: Callable[[], None] | None = None
        self.timeouts = 0  # calls given up for want of a reply
        self.outside_changes = 0
        node.create_timer(min(0.05, timeout_s / 4.0), self._expire, clock=Clock(clock_type=ClockType.STEADY_TIME))

    @property
    def pending(self) -> int:
        """Calls in flight."""
        return len(self._calls)

    def ready(self) -> bool:
        """Whether every boat's service is available."""
        return all(c.service_is_ready() for c in self.clients)

    def request(self, anchored: np.ndarray, then: Callable[[], None]) -> bool:
        """Request the boats whose anchoring differs from the sim's as last known; True when requests went
        out (``then`` runs once each is answered or given up), False when there was nothing to send (``then``
        not called). A boat whose service is not available, or whose call fails, is requested again next time."""
        for i, want in enumerate(bool(a) for a in anchored):
            if self._known[i] == want:
                continue
            if not self.clients:
                self._faults.count(f"{self.boats[i]}/set_anchored", NO_ANCHORING,
                                   f"{self.boats[i]} sails on: this world has no anchoring (anchoring:=false)")
                continue
            client = self.clients[i]
            if not client.service_is_ready():
                self._node.get_logger().warning(f"{client.service_name} is not available; anchoring of {self.boats[i]} "
                                                "will be retried next frame", throttle_duration_sec=2.0)
                continue
            self._heard.pop(i, None)
            self._send(i, want, 1)
        if not self._calls:
            return False
        self._then = then
        return True

    def _send(self, i: int, want: bool, attempt: int) -> None:
        future = self.clients[i].call_async(SetBool.Request(data=want))
        call = self._calls[i] = _Call(want, future, time.monotonic() + self.timeout_s, attempt)
        future.add_done_callback(lambda _f, i=i, call=call: self._on_reply(i, call))

    def _on_reply(self, i: int, call: _Call) -> None:
        if self._calls.get(i) is not call:
            return  # a reply to a call given up: its retry, or the next frame, decides
        del self._calls[i]
        try:
            response = call.future.result()
            ok = response is not None and response.success
        except Exception as exc:  # any service failure means: retry next frame
            ok, response = False, exc
        if ok:
            self._known[i] = call.want
            heard = self._heard.pop(i, None)
            if heard is not None and heard != call.want:
                self._outside_change(i, heard)
        else:
            self._known[i] = None
            self._node.get_logger().warning(f"set_anchored({call.want}) for {self.boats[i]} failed: {response}",
                                            throttle_duration_sec=2.0)
        self._finish()

    def _expire(self) -> None:
        """Give up the calls past their deadline: send each again, or after its retries let the frame go on."""
        now = time.monotonic()
        for i, call in list(self._calls.items()):
            if now < call.deadline or call.future.done():
                continue
            self.clients[i].remove_pending_request(call.future)
            self.timeouts += 1
            attempts = 1 + self.retries
            self._faults.count(self.clients[i].service_name, LOST_REPLY,
                               f"set_anchored({call.want}) for {self.boats[i]}: no reply within {self.timeout_s} s "
                               f"(attempt {call.attempt} of {attempts})")
            if call.attempt < attempts:
                self._send(i, call.want, call.attempt + 1)
                continue
            del self._calls[i]
            self._known[i] = None
            self._heard.pop(i, None)
            self._node.get_logger().error(
                f"set_anchored({call.want}) for {self.boats[i]}: no reply to {attempts} attempts; the frame goes on "
                "and the next one requests it again", throttle_duration_sec=2.0)
        self._finish()

    def _finish(self) -> None:
        if not self._calls and self._then is not None:
            then, self._then = self._then, None
            then()

    def _on_report(self, i: int, anchored: bool) -> None:
        if i in self._calls:
            self._heard[i] = anchored
        elif self._known[i] is not None and anchored != self._known[i]:
            self._outside_change(i, anchored)

    def _outside_change(self, i: int, anchored: bool) -> None:
        """The sim reports a state the agent did not ask for: take it as known, so the next frame asks again."""
        self._known[i] = anchored
        self.outside_changes += 1
        state = "anchored" if anchored else "released"
        self._faults.count(self.reports[i].topic_name, OUTSIDE_CHANGE, f"{self.boats[i]} was {state} by another "
                           "node; the next frame requests the schedule's anchoring again")
