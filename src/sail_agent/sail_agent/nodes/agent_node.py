"""agent_node (node ``sail_agent``): the shared Q-learner and the paper's schedule in the graph.

Topics, parameters and decisions are in the package README. The node reads the world
description, pairs each boat's messages by stamp (``sail_agent.core.FrameInputs``), calls
``SharedAgent.step`` once per frame and answers with stamped commands.
"""

from __future__ import annotations

from collections import deque
from functools import lru_cache, partial
import json
import sys
import time

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from sail_common.clock import NS_PER_S, stamp_ns
from sail_common.description import WorldListener
from sail_common.faults import FaultCounter
from sail_common.frames import jump_message
from sail_common.hops import hop_log
from sail_common.messages import pose_fault
from sail_common.params import declare
from sail_common.qos import COMMAND, LATCHED, stream_qos
from sail_common.records import REWARD, TAKEOVER, RecordLayout
from sail_common.runtime import run
from sail_common.wire import subscribe
from sail_common.wire_out import TwistTemplate
from sail_common.world import WorldDescription, WorldMismatch
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from sail_agent.core import STRAIGHT, CheckpointError, Decision, take_teacher_actions, yaw_rate_of_action
from sail_agent.core.agent import progress as agent_progress
from sail_agent.core.agent import teacher_rounds
from sail_agent.core.checkpointing import Checkpoints
from sail_agent.core.frame_inputs import FrameInput, FrameInputs
from sail_agent.core.warm import compile_kernels
from sail_agent.nodes.agent_params import LEARNER, AgentNodeParams, specs
from sail_agent.nodes.anchoring import Anchoring


@lru_cache(maxsize=16)
def _layout(blocks: tuple) -> RecordLayout:
    return RecordLayout(blocks)


def record_fault(msg: PointCloud2) -> str | None:
    """Why ``msg`` is not a record of named float32 blocks (``sail_common.records``), or None."""
    blocks = tuple((f.name, f.count) for f in msg.fields)
    if not blocks or any(f.datatype != PointField.FLOAT32 or f.count < 1 for f in msg.fields):
        return f"fields {list(blocks)} are not float32 blocks"
    return _layout(blocks).fault(msg)


def _time(ns: int) -> Time:
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


class CommandOutputs:
    """The robots' ``cmd_vel`` publishers, each with its TwistStamped serialised once (``sail_common.wire_out``),
    its stamp and yaw rate patched in for every frame."""

    def __init__(self, node: Node, boats: list[str], teachers: list[str]):
        self._outputs = []
        for i, boat in enumerate(boats):
            if boat not in teachers:
                msg = TwistStamped()
                msg.header.frame_id = f"{boat}/base_link"
                self._outputs.append((i, node.create_publisher(TwistStamped, f"{boat}/cmd_vel", COMMAND),
                                      TwistTemplate(msg)))

    def publish(self, stamp: int, rates: np.ndarray) -> None:
        """Each robot's yaw rate of ``rates`` (one per boat), stamped with the frame ``stamp`` (ns)."""
        header_stamp = _time(stamp)
        for i, pub, template in self._outputs:
            pub.publish(template.bytes_of(header_stamp, float(rates[i])))


class FrameSubscriptions:
    """Every boat's per-frame topics (``state``, ``reward``, ``odom``, and ``takeover`` for the watched robots) read
    from their bytes (sail_common.wire) into FrameInputs; each released frame goes to ``take``."""

    def __init__(self, node: Node, inputs: FrameInputs, take, qos):
        self.node, self.inputs, self.take = node, inputs, take
        self.boats = inputs.boat_names
        self.newest_stamp = 0  # the newest frame heard of, ns
        drop = node.faults.drop
        for i, boat in enumerate(self.boats):
            subscribe(node, PointCloud2, f"{boat}/state", lambda m, i=i: self._on_state(i, m), qos, drop)
            subscribe(node, PointCloud2, f"{boat}/reward", lambda m, i=i: self._on_reward(i, m), qos, drop)
            subscribe(node, Odometry, f"{boat}/odom", lambda m, i=i: self._on_odom(i, m), qos, drop)
        for i in inputs.takeover_boats:
            subscribe(node, PointCloud2, f"{self.boats[i]}/takeover", lambda m, i=i: self._on_takeover(i, m), qos,
                      drop)

    def _stamp(self, i: int, kind: str, msg) -> int | None:
        stamp = msg.header.stamp
        if stamp.sec < 0 or stamp.nanosec >= NS_PER_S:
            self.node.faults.drop(f"{self.boats[i]}/{kind}", "invalid stamp")
            return None
        ns = stamp_ns(stamp)
        self.newest_stamp = max(self.newest_stamp, ns)
        return ns

    def _on_state(self, i: int, msg: PointCloud2) -> None:
        stamp = self._stamp(i, "state", msg)
        if stamp is not None:
            self.node.hops.mark(stamp, f"state:{self.boats[i]}")
            fault = record_fault(msg)
            values = None if fault else np.frombuffer(msg.data, dtype=np.float32)
            self.take(self.inputs.state(i, stamp, values, fault))

    def _on_reward(self, i: int, msg: PointCloud2) -> None:
        stamp = self._stamp(i, "reward", msg)
        if stamp is not None:
            fault = REWARD.fault(msg)
            reward = 0.0 if fault else float(REWARD.values(msg)[0])
            self.take(self.inputs.reward(i, stamp, reward, fault))

    def _on_odom(self, i: int, msg: Odometry) -> None:
        stamp = self._stamp(i, "odom", msg)
        if stamp is not None:
            self.take(self.inputs.odom(i, stamp, float(msg.twist.twist.angular.z), pose_fault(msg.pose.pose)))

    def _on_takeover(self, i: int, msg: PointCloud2) -> None:
        stamp = self._stamp(i, "takeover", msg)
        if stamp is not None:
            fault = TAKEOVER.fault(msg)
            values = (0.0, 0.0) if fault else TAKEOVER.values(msg)
            self.take(self.inputs.takeover(i, stamp, float(values[0]), float(values[1]), fault))


class AgentNode(Node):
    """Messages to FrameInputs, each released frame to SharedAgent.step, decisions to anchoring and commands."""

    def __init__(self, **kwargs):
        super().__init__("sail_agent", **kwargs)
        learner = declare(self, [LEARNER], lambda learner: learner)  # its preset: the other parameters' defaults
        p = self.params = declare(self, specs(learner), partial(AgentNodeParams.of, learner=learner))
        unknown = [t for t in p.teacher_boats if t not in p.boats]
        if unknown:
            raise InvalidParameterValueException("teacher_boats", p.teacher_boats, f"{unknown} not among boats")
        self.checkpoints = Checkpoints(p.checkpoint_path, p.checkpoint_interval_steps, p.resume)
        if p.evaluate and not self.checkpoints.resumes:
            raise InvalidParameterValueException(
                "evaluate", True, "evaluate needs resume:=true and an existing checkpoint_path with a partition")
        self.boats = list(p.boats)
        self.faults = FaultCounter(self)
        self.agent = None  # made in _on_world, with the world's values
        self.inputs: FrameInputs | None = None
        self.anchoring: Anchoring | None = None
        self._queue: deque[FrameInput] = deque()
        self.frame_subscriptions: FrameSubscriptions | None = None
        self.commands: CommandOutputs | None = None
        self.hops = hop_log(self.get_fully_qualified_name())
        self._phase_pub = self.create_publisher(String, "~/phase", LATCHED)
        self._reward_pub = self.create_publisher(Float64MultiArray, "~/summed_reward", LATCHED)
        self._progress_pub = self.create_publisher(String, "~/progress", LATCHED)
        self._teacher_rounds = -1  # the teacher rounds of the last progress published
        self.create_service(Trigger, "~/save_checkpoint", self._on_save_request)
        self.world = WorldListener(self, self._on_world, self.faults, on_restart=self._on_restart)

    def _on_world(self, world: WorldDescription) -> None:
        p = self.params
        outside = [b for b in self.boats if b not in world.boats]
        if outside:
            raise WorldMismatch(f"boats: the world has {list(world.boats)}, the agent's boats parameter "
                                f"{self.boats} ({outside} not in the world)")
        try:
            self.agent = self.checkpoints.start(p.agent_config().in_world(world), self.boats, p.teacher_boats,
                                                p.state_size)
        except (CheckpointError, OSError) as exc:
            raise InvalidParameterValueException("checkpoint_path", p.checkpoint_path, str(exc)) from exc
        compile_kernels(self.agent.config, self.boats, p.teacher_boats, p.state_size)  # before it listens
        takeover_boats = p.robots if self.agent.config.takeover else []
        watched = [self.boats.index(b) for b in takeover_boats]
        self.inputs = FrameInputs(self.boats, p.state_size, self.agent.config.turn_rate_radps, time.monotonic,
                                  p.missing_boat_timeout_s, self.faults.drop, watched)
        self.taught = np.zeros(len(self.boats), dtype=np.bool_)  # the robots the teacher sailed in the last frame
        self.anchoring = Anchoring(self, self.boats, self.faults, p.service_timeout_s, p.service_retries,
                                   p.anchoring)
        self.frame_subscriptions = FrameSubscriptions(self, self.inputs, self._take, stream_qos(p.mode))
        self.commands = CommandOutputs(self, self.boats, list(p.teacher_boats))
        # Steady clock: in lockstep the sim clock stands still while a boat is silent.
        self.create_timer(min(0.05, p.missing_boat_timeout_s), lambda: self._take(self.inputs.poll()),
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._phase_pub.publish(String(data=self.agent.phase.value))
        self._publish_progress()
        resumed = f", resumed from {p.checkpoint_path}" if self.checkpoints.resumes else ""
        resumed += f", the teacher's takeovers of {takeover_boats}" if takeover_boats else ""
        self.get_logger().info(
            f"serving boats {self.boats} (teachers {list(p.teacher_boats)}), mode {p.mode}, "
            f"{self.agent.config.learner} learner, m = {self.agent.config.m}, "
            f"turn rate {world.turn_rate_radps:.4f} rad/s, target reward "
            f"{world.reward_target}, {world.targets_per_round} targets a round, phase {self.agent.phase.value} "
            f"at step {self.agent.step_count}{resumed}")

    # --- frames -------------------------------------------------------------------------------

    def _take(self, frames: list[FrameInput]) -> None:
        """Step the released frames in order; a frame waits while the previous one's anchoring is pending."""
        self._queue.extend(frames)
        while self._queue and not self.anchoring.pending:
            self._step(self._queue.popleft())

    def _on_restart(self) -> None:
        """A sim (re)started the world: its frames start anew, and no transition spans the break."""
        if self.inputs is not None:
            self.agent.forget_pending()
            self._take(self.inputs.restart())

    def _step(self, frame: FrameInput) -> None:
        self.hops.mark(frame.stamp, "frame")
        if frame.after_jump:  # no transition spans the break
            self.get_logger().warning(jump_message(self.inputs.assembler))
            self.agent.forget_pending()
        taught = self.taught if frame.teacher_actions is not None else None
        decision = self.agent.step(frame.states, frame.rewards, frame.applied, frame.present, taught)
        self._report(decision)
        if self.checkpoints.due(decision.step):
            self.save_checkpoint()
        actions = decision.actions
        if frame.teacher_actions is not None:
            take_teacher_actions(decision.phase, actions, frame.teacher_actions, self.taught)
        if not self.anchoring.request(decision.anchored, lambda: self._after_anchoring(frame.stamp, actions)):
            self._publish_commands(frame.stamp, actions)

    def _after_anchoring(self, stamp: int, actions: np.ndarray) -> None:
        self._publish_commands(stamp, actions)
        self._take([])

    def _publish_commands(self, stamp: int, actions: np.ndarray) -> None:
        self.commands.publish(stamp, yaw_rate_of_action(actions, self.agent.config.turn_rate_radps))
        self.hops.mark(stamp, "command")

    def _report(self, decision: Decision) -> None:
        if decision.phase_change is not None:
            self.get_logger().info(f"phase change at {decision.phase_change}")
            self._phase_pub.publish(String(data=decision.phase.value))
            self._publish_progress()
        elif self._teacher_rounds != teacher_rounds(self.agent):
            self._publish_progress()
        if decision.summed_reward_row is not None:
            self._reward_pub.publish(Float64MultiArray(data=[float(v) for v in decision.summed_reward_row]))

    def _publish_progress(self) -> None:
        """``~/progress``: where the schedule stands (``sail_agent.core.agent.progress``), as JSON, on every phase
        change and every teacher round."""
        progress = agent_progress(self.agent)
        self._teacher_rounds = progress["teacher_rounds"]
        self._progress_pub.publish(String(data=json.dumps(progress)))

    # --- checkpoints and shutdown -------------------------------------------------------------

    def save_checkpoint(self) -> tuple[bool, str]:
        """Write the checkpoint now; (success, message)."""
        if self.agent is None:
            return False, "no world description yet, so no agent"
        ok, message = self.checkpoints.save(self.agent)
        if not ok:
            self.get_logger().error(message)
        return ok, message

    def _on_save_request(self, request, response):
        response.success, response.message = self.save_checkpoint()
        return response

    def on_shutdown(self) -> None:
        """Last checkpoint, and straight-ahead commands (stamped with the newest frame heard of)."""
        if self.params.checkpoint_path and self.agent is not None:
            ok, message = self.save_checkpoint()
            self.get_logger().info(message)
        if self.agent is not None:
            straight = np.full(len(self.boats), STRAIGHT, dtype=np.int64)
            self._publish_commands(self.frame_subscriptions.newest_stamp, straight)


def main(args=None):
    sys.exit(run(AgentNode, args))


if __name__ == "__main__":
    main()
