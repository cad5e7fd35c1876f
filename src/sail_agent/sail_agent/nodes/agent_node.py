"""agent_node (node ``sail_agent``): the shared Q-learner and the paper's schedule in the graph.

Per boat in ``boats`` it subscribes ``<boat>/state`` (std_msgs/Float32MultiArray),
``<boat>/reward`` (std_msgs/Float32) and ``<boat>/odom`` (nav_msgs/Odometry: the
header stamp names the frame, ``twist.angular.z`` is the yaw rate applied during
the last frame, from which the teacher's action is read), all with
``sail_common.qos.stream_qos(mode)``. It publishes ``<robot>/cmd_vel``
(geometry_msgs/Twist, ``COMMAND`` QoS) for every boat not in ``teacher_boats``,
also while anchored, so that lockstep never waits on it.

Frames: in lockstep the k-th state, reward and odom of a boat belong together
(every topic carries at most one message per boat and frame in flight, reliably).
In realtime the streams are best effort and a lost message would shift that order
for good, so a boat's state, reward and odom are paired by arrival time instead: the
three of a frame arrive within a millisecond or so, frames 25 ms apart, so the newest
of each stream pairs when all three came within ``pairing_window_s`` (half a frame);
an older one is discarded. A lost message costs its boat that frame only.
Boats are grouped by odom stamp, and ``SharedAgent.step`` (sail_agent.core, the same call
as in the headless trainer) runs once per frame with all boats in ``boats`` order.
A boat whose messages for a frame are missing when a newer frame arrives for
another boat, or after ``missing_boat_timeout_s`` of wall time, is marked not
present for it: the others never stall. Malformed messages (wrong length,
NaN/inf) are dropped with a throttled warning, counted on ``~/input_faults``, and
make their boat not present for that frame.

Anchoring: the agent owns ``/<boat>/set_anchored`` (std_srvs/SetBool) on the
sim. When a frame's decision changes what is anchored, the requests go out with
``call_async`` and that frame's commands are published only when every response
has come back, so in lockstep the change takes effect at the same frame as in
the headless loop (the sim applies requests before its next step).

Progress: ``~/phase`` (std_msgs/String, latched: ``record``, ``teach``,
``anchor``, ``done``, ``evaluate``), ``~/summed_reward`` (std_msgs/Float64MultiArray
``[step, summed reward of all boats over the last measure_every_steps frames]``,
latched, one message per window). Service ``~/save_checkpoint``
(std_srvs/Trigger). Checkpoints are written every ``checkpoint_interval_steps``
frames and on shutdown when ``checkpoint_path`` is set; with ``resume`` an existing
checkpoint is loaded and must match the parameters (else the node refuses to
start and leaves the file alone).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import os
import sys
import time

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from sail_common.clock import stamp_ns
from sail_common.faults import FaultCounter
from sail_common.params import ParamSpec, declare
from sail_common.qos import COMMAND, LATCHED, STEPPING_MODES, stream_qos
from sail_common.runtime import run
from std_msgs.msg import Float32, Float32MultiArray, Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger

from sail_agent.core import (
    DEFAULT_TURN_RATE_RADPS,
    DISCRETISERS,
    STRAIGHT,
    AgentConfig,
    CheckpointError,
    InvalidInput,
    SharedAgent,
    action_of_yaw_rate,
    yaw_rate_of_action,
)

_DEFAULTS = AgentConfig()
QUEUE_LIMIT = 200  # messages per boat and stream waiting for their partners


def _boats_check(value):
    if not value:
        return "boats must not be empty"
    if len(set(value)) != len(value):
        return f"boats must be distinct, got {list(value)}"
    return None


SPECS = [
    ParamSpec("boats", ["teacher", "robot1", "robot2"], "every boat the agent serves, in update order",
              read_only=True, check=_boats_check),
    ParamSpec("teacher_boats", ["teacher"], "boats driven by the teacher (their applied actions teach Q)",
              read_only=True),
    ParamSpec("mode", "realtime", "stepping mode of the sim (QoS of the per-frame streams)",
              choices=STEPPING_MODES, read_only=True),
    ParamSpec("state_size", 72, "length of every state vector; other lengths are dropped", low=1, high=100000,
              read_only=True),
    ParamSpec("m", _DEFAULTS.m, "number of Voronoi generators (discrete states)", low=1, high=100000,
              read_only=True),
    ParamSpec("alpha", _DEFAULTS.alpha, "learning rate", low=0.0, high=1.0, read_only=True),
    ParamSpec("gamma", _DEFAULTS.gamma, "discount per frame", low=0.0, high=1.0, read_only=True),
    ParamSpec("epsilon", _DEFAULTS.epsilon, "probability of a softmax instead of a greedy choice", low=0.0,
              high=1.0, read_only=True),
    ParamSpec("beta", _DEFAULTS.beta, "softmax inverse temperature (1/reward unit)", low=0.0, high=1000.0,
              read_only=True),
    ParamSpec("discretiser", _DEFAULTS.discretiser, "how generators are chosen from the recorded states",
              choices=DISCRETISERS, read_only=True),
    ParamSpec("kmeans_iterations", _DEFAULTS.kmeans_iterations, "Lloyd iterations of k-means", low=1, high=10000,
              read_only=True),
    ParamSpec("record_rounds", _DEFAULTS.record_rounds, "teacher rounds recorded before partitioning", low=1,
              high=1000, read_only=True),
    ParamSpec("teach_rounds", _DEFAULTS.teach_rounds, "teacher rounds per teaching phase", low=0, high=100000,
              read_only=True),
    ParamSpec("anchor_steps", _DEFAULTS.anchor_steps, "frames per anchor phase", low=0, high=10**12,
              read_only=True),
    ParamSpec("total_steps", _DEFAULTS.total_steps, "frames until the schedule is done", low=0, high=10**12,
              read_only=True),
    ParamSpec("measure_every_steps", _DEFAULTS.measure_every_steps, "window of the summed-reward measurement",
              low=1, high=10**12, read_only=True),
    ParamSpec("target_reward", _DEFAULTS.target_reward, "a reward >= this means a boat entered its target",
              low=-1e12, high=1e12, read_only=True),
    ParamSpec("seed", _DEFAULTS.seed, "seed of the agent's random generator", low=0, high=2**62, read_only=True),
    ParamSpec("evaluate", False, "greedy acting without updates or schedule (needs resume from a checkpoint)",
              read_only=True),
    ParamSpec("checkpoint_path", "", "checkpoint file ('' = no checkpoints)", read_only=True),
    ParamSpec("checkpoint_interval_steps", 100_000, "frames between periodic checkpoints (0 = only on shutdown "
              "and on request)", low=0, high=10**12, read_only=True),
    ParamSpec("resume", False, "load checkpoint_path at start if it exists (it must match these parameters)",
              read_only=True),
    ParamSpec("turn_rate_radps", DEFAULT_TURN_RATE_RADPS, "yaw rate of a turn action, rad/s (1 deg per frame)",
              low=1e-6, high=100.0, read_only=True),
    ParamSpec("pairing_window_s", 0.0125, "realtime: a boat's state, reward and odom pair only when all three "
              "arrived within this wall time (half a frame at 40 fps)", low=0.0001, high=10.0, read_only=True),
    ParamSpec("missing_boat_timeout_s", 0.5, "wall time after which a frame goes on without a silent boat",
              low=0.001, high=60.0, read_only=True),
]


@dataclass(frozen=True)
class AgentNodeParams:
    boats: list
    teacher_boats: list
    mode: str
    state_size: int
    m: int
    alpha: float
    gamma: float
    epsilon: float
    beta: float
    discretiser: str
    kmeans_iterations: int
    record_rounds: int
    teach_rounds: int
    anchor_steps: int
    total_steps: int
    measure_every_steps: int
    target_reward: float
    seed: int
    evaluate: bool
    checkpoint_path: str
    checkpoint_interval_steps: int
    resume: bool
    turn_rate_radps: float
    missing_boat_timeout_s: float
    pairing_window_s: float

    def agent_config(self) -> AgentConfig:
        names = AgentConfig.__dataclass_fields__
        return AgentConfig(**{k: getattr(self, k) for k in names})


class AgentNode(Node):
    """Thin ROS layer around sail_agent.core.SharedAgent."""

    def __init__(self, **kwargs):
        super().__init__("sail_agent", **kwargs)
        p = self.params = declare(self, SPECS, AgentNodeParams)
        unknown = [t for t in p.teacher_boats if t not in p.boats]
        if unknown:
            raise InvalidParameterValueException("teacher_boats", p.teacher_boats, f"{unknown} not among boats")
        self.agent = self._make_agent(p)
        self.boats = list(p.boats)
        n = len(self.boats)
        self.faults = FaultCounter(self)
        qos = stream_qos(p.mode)
        # Per boat FIFOs of the three streams; None marks a dropped (malformed) message so order pairing holds.
        # Bounded: a boat whose perception never publishes must not grow memory without end.
        self._states = [deque(maxlen=QUEUE_LIMIT) for _ in range(n)]
        self._rewards = [deque(maxlen=QUEUE_LIMIT) for _ in range(n)]
        self._odoms = [deque(maxlen=QUEUE_LIMIT) for _ in range(n)]
        # Realtime pairing: per boat the newest (arrival time, value) of [state, reward, odom] (None: none yet).
        self._realtime = p.mode == "realtime"
        self._newest: list[list[tuple[float, object] | None]] = [[None, None, None] for _ in range(n)]
        self._frames: dict[int, dict[int, tuple | None]] = {}
        self._frame_seen: dict[int, float] = {}
        self._last_stamp = -1
        self._awaiting_anchor = 0
        self._sent_anchored: list[bool | None] = [None] * n
        self._states_buf = np.zeros((n, p.state_size))
        self._robots = [i for i, b in enumerate(self.boats) if b not in p.teacher_boats]
        for i, boat in enumerate(self.boats):
            self.create_subscription(Float32MultiArray, f"{boat}/state", lambda m, i=i: self._on_state(i, m), qos)
            self.create_subscription(Float32, f"{boat}/reward", lambda m, i=i: self._on_reward(i, m), qos)
            self.create_subscription(Odometry, f"{boat}/odom", lambda m, i=i: self._on_odom(i, m), qos)
        self._cmd_pubs = {i: self.create_publisher(Twist, f"{self.boats[i]}/cmd_vel", COMMAND) for i in self._robots}
        self._anchor_clients = [self.create_client(SetBool, f"{boat}/set_anchored") for boat in self.boats]
        self._phase_pub = self.create_publisher(String, "~/phase", LATCHED)
        self._reward_pub = self.create_publisher(Float64MultiArray, "~/summed_reward", LATCHED)
        self.create_service(Trigger, "~/save_checkpoint", self._on_save_request)
        # Wall-clock timer: in lockstep the sim clock stands still while a boat is silent.
        self.create_timer(min(0.05, p.missing_boat_timeout_s), self._on_timeout_check,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._publish_phase()
        self.get_logger().info(
            f"serving boats {self.boats} (teachers {list(p.teacher_boats)}), mode {p.mode}, m = {p.m}, "
            f"{p.discretiser} partition, phase {self.agent.phase.value} at step {self.agent.step_count}")

    # --- start-up -----------------------------------------------------------------------------

    def _make_agent(self, p: AgentNodeParams) -> SharedAgent:
        config = p.agent_config()
        if p.resume and p.checkpoint_path and os.path.exists(p.checkpoint_path):
            try:
                agent = SharedAgent.load(p.checkpoint_path, config, p.boats, p.teacher_boats, p.state_size)
            except (CheckpointError, OSError) as exc:
                raise InvalidParameterValueException("checkpoint_path", p.checkpoint_path, str(exc)) from exc
            self.get_logger().info(f"resumed from {p.checkpoint_path} at step {agent.step_count}")
            return agent
        if p.evaluate:
            raise InvalidParameterValueException(
                "evaluate", True, "evaluate needs resume:=true and an existing checkpoint_path with a partition")
        return SharedAgent(config, p.boats, p.teacher_boats, p.state_size)

    # --- inputs -------------------------------------------------------------------------------

    def _topic(self, i: int, name: str) -> str:
        return f"{self.boats[i]}/{name}"

    def _on_state(self, i: int, msg: Float32MultiArray) -> None:
        x = np.asarray(msg.data, dtype=np.float64)
        if x.shape != (self.params.state_size,):
            self.faults.drop(self._topic(i, "state"), f"length {x.size}, expected {self.params.state_size}")
            x = None
        elif not np.all(np.isfinite(x)):
            self.faults.drop(self._topic(i, "state"), "non-finite value")
            x = None
        if self._realtime:
            self._pair_newest(i, 0, x)
            return
        self._states[i].append(x)
        self._pair(i)

    def _on_reward(self, i: int, msg: Float32) -> None:
        r = float(msg.data)
        if not np.isfinite(r):
            self.faults.drop(self._topic(i, "reward"), "non-finite reward")
            r = None
        if self._realtime:
            self._pair_newest(i, 1, r)
            return
        self._rewards[i].append(r)
        self._pair(i)

    def _on_odom(self, i: int, msg: Odometry) -> None:
        w = float(msg.twist.twist.angular.z)
        action = None
        if np.isfinite(w):
            action = action_of_yaw_rate(w, self.params.turn_rate_radps)
        else:
            self.faults.drop(self._topic(i, "odom"), "non-finite yaw rate")
        if self._realtime:
            self._pair_newest(i, 2, (stamp_ns(msg.header.stamp), action))
            return
        self._odoms[i].append((stamp_ns(msg.header.stamp), action))
        self._pair(i)

    def _pair_newest(self, i: int, slot: int, value) -> None:
        """Realtime: pair a boat's newest state, reward and odom once all three arrived within the window."""
        now = time.monotonic()
        newest = self._newest[i]
        newest[slot] = (now, value)
        if any(item is None or now - item[0] > self.params.pairing_window_s for item in newest):
            return
        (_, x), (_, r), (_, (stamp, action)) = newest
        self._newest[i] = [None, None, None]
        if stamp <= self._last_stamp:
            return  # that frame already went on without this boat
        entry = None if x is None or r is None or action is None else (x, r, action)
        self._frames.setdefault(stamp, {})[i] = entry
        self._frame_seen.setdefault(stamp, now)
        self._dispatch()

    def _pair(self, i: int) -> None:
        newest = None
        while self._states[i] and self._rewards[i] and self._odoms[i]:
            x, r, (stamp, action) = self._states[i].popleft(), self._rewards[i].popleft(), self._odoms[i].popleft()
            if stamp <= self._last_stamp:
                continue  # that frame went on without this boat
            entry = None if x is None or r is None or action is None else (x, r, action)
            self._frames.setdefault(stamp, {})[i] = entry
            self._frame_seen.setdefault(stamp, time.monotonic())
            newest = stamp
        if newest is not None:
            self._dispatch()

    # --- frames -------------------------------------------------------------------------------

    def _dispatch(self, timed_out: bool = False) -> None:
        while self._frames and not self._awaiting_anchor:
            stamp = min(self._frames)
            entries = self._frames[stamp]
            complete = len(entries) == len(self.boats)
            newer = len(self._frames) > 1
            waited = time.monotonic() - self._frame_seen[stamp] >= self.params.missing_boat_timeout_s
            if not (complete or newer or (timed_out and waited)):
                return
            del self._frames[stamp]
            del self._frame_seen[stamp]
            self._last_stamp = stamp
            if not complete and not self._realtime:
                self._resync(stamp, entries, by_timeout=not newer)
            self._step(stamp, entries)

    def _resync(self, stamp: int, entries: dict, by_timeout: bool) -> None:
        """Lockstep: a frame goes on without some boats; drop what they have queued of it or before.

        A message lost at start-up (a perception node not yet matched) would otherwise leave that boat's
        three queues a frame apart for good. The sim's odom and reward of a frame travel together; when
        the frame went on by the timeout, nothing newer can be queued yet (the sim waits for the
        robots' answers), so whatever a missing boat has queued belongs to it and is dropped whole."""
        for i in range(len(self.boats)):
            if i in entries:
                continue
            odoms, rewards = self._odoms[i], self._rewards[i]
            while odoms and odoms[0][0] <= stamp:
                odoms.popleft()
                if rewards:
                    rewards.popleft()
            if by_timeout:
                odoms.clear()
                rewards.clear()
                self._states[i].clear()

    def _on_timeout_check(self) -> None:
        if self._frames:
            self._dispatch(timed_out=True)

    def _step(self, stamp: int, entries: dict) -> None:
        n = len(self.boats)
        present = np.zeros(n, dtype=bool)
        rewards = np.zeros(n)
        applied = np.full(n, STRAIGHT, dtype=np.int64)
        states = self._states_buf
        for i, entry in entries.items():
            if entry is not None:
                states[i], rewards[i], applied[i] = entry
                present[i] = True
        if not present.all():
            # Counted like a dropped input, so a run can show that every frame reached the agent whole.
            missing = ", ".join(self.boats[i] for i in np.flatnonzero(~present))
            self.faults.drop("frame", f"went on without {missing}")
        try:
            decision = self.agent.step(states, rewards, applied, present)
        except InvalidInput as exc:  # inputs are validated above; this is a guard, not a path
            self.faults.drop("frame", str(exc))
            return
        if decision.phase_change is not None:
            self.get_logger().info(f"phase change at {decision.phase_change}")
            self._publish_phase()
        if decision.summed_reward_row is not None:
            self._reward_pub.publish(Float64MultiArray(data=[float(v) for v in decision.summed_reward_row]))
        interval = self.params.checkpoint_interval_steps
        if interval and self.params.checkpoint_path and decision.step % interval == 0:
            self.save_checkpoint()
        self._anchor_then_publish(decision.anchored, decision.actions)

    def _anchor_then_publish(self, anchored: np.ndarray, actions: np.ndarray) -> None:
        requests = []
        for i, want in enumerate(anchored):
            want = bool(want)
            if self._sent_anchored[i] == want:
                continue
            client = self._anchor_clients[i]
            if not client.service_is_ready():
                self.get_logger().warning(f"{client.srv_name} is not available; anchoring of {self.boats[i]} "
                                          "will be retried next frame", throttle_duration_sec=2.0)
                continue
            requests.append((i, want, client))
        if not requests:
            self._publish_commands(actions)
            return
        actions = actions.copy()
        self._awaiting_anchor = len(requests)
        for i, want, client in requests:
            future = client.call_async(SetBool.Request(data=want))
            future.add_done_callback(lambda f, i=i, want=want: self._on_anchored(f, i, want, actions))

    def _on_anchored(self, future, i: int, want: bool, actions: np.ndarray) -> None:
        try:
            response = future.result()
            ok = response is not None and response.success
        except Exception as exc:  # any service failure means: retry next frame
            ok, response = False, exc
        if ok:
            self._sent_anchored[i] = want
        else:
            self.get_logger().warning(f"set_anchored({want}) for {self.boats[i]} failed: {response}")
        self._awaiting_anchor -= 1
        if self._awaiting_anchor == 0:
            self._publish_commands(actions)
            self._dispatch()

    def _publish_commands(self, actions: np.ndarray) -> None:
        rates = yaw_rate_of_action(actions, self.params.turn_rate_radps)
        for i, pub in self._cmd_pubs.items():
            msg = Twist()
            msg.angular.z = float(rates[i])
            pub.publish(msg)

    # --- progress and checkpoints -------------------------------------------------------------

    def _publish_phase(self) -> None:
        self._phase_pub.publish(String(data=self.agent.phase.value))

    def save_checkpoint(self) -> tuple[bool, str]:
        """Write the checkpoint now; (success, message)."""
        path = self.params.checkpoint_path
        if not path:
            return False, "no checkpoint_path set"
        try:
            self.agent.save(path)
        except OSError as exc:
            self.get_logger().error(f"checkpoint to {path} failed: {exc}")
            return False, f"checkpoint to {path} failed: {exc}"
        return True, f"saved step {self.agent.step_count} to {path}"

    def _on_save_request(self, request, response):
        response.success, response.message = self.save_checkpoint()
        return response

    def on_shutdown(self) -> None:
        """Last checkpoint, and straight-ahead commands so no robot keeps turning."""
        if self.params.checkpoint_path:
            ok, message = self.save_checkpoint()
            self.get_logger().info(message)
        self._publish_commands(np.full(len(self.boats), STRAIGHT, dtype=np.int64))


def main(args=None):
    sys.exit(run(AgentNode, args))


if __name__ == "__main__":
    main()
