"""agent_node against a scripted frame source in one executor: pairing, anchoring order, faults, silent boats.

The harness plays the sim's and perception's topics and the sim's set_anchored
services with exact per-frame control; the full graph with the real sim_node and
perception_node is in test_agent_graph.py.
"""

import json
import time

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sail_agent.core import DEFAULT_TURN_RATE_RADPS, Phase, SharedAgent
from sail_agent.nodes.agent_node import AgentNode
from sail_common.clock import frame_stamp
from sail_common.qos import COMMAND, LATCHED, LOCKSTEP
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from std_msgs.msg import Float32, Float32MultiArray, Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger

BOATS = ["teacher", "robot1", "robot2"]
D = 4


class Harness:
    """Publishes frames for every boat, serves set_anchored, and logs what the agent does, in order."""

    def __init__(self, node, executor, qos=LOCKSTEP):
        self.node, self.executor = node, executor
        self.log: list[tuple] = []
        self.pubs = {b: (node.create_publisher(Float32MultiArray, f"/{b}/state", qos),
                         node.create_publisher(Float32, f"/{b}/reward", qos),
                         node.create_publisher(Odometry, f"/{b}/odom", qos)) for b in BOATS}
        self.anchored = {}
        for b in BOATS:
            node.create_service(SetBool, f"/{b}/set_anchored", lambda req, res, b=b: self._anchor(b, req, res))
        self.cmds = {b: [] for b in BOATS[1:]}
        for b in BOATS[1:]:
            node.create_subscription(Twist, f"/{b}/cmd_vel", lambda m, b=b: self._cmd(b, m), COMMAND)
        self.rng = np.random.default_rng(0)
        self.frame = 0

    def _anchor(self, boat, request, response):
        self.anchored[boat] = request.data
        self.log.append(("anchor", boat, request.data, self.frame))
        response.success = True
        return response

    def _cmd(self, boat, msg):
        self.cmds[boat].append(msg.angular.z)
        self.log.append(("cmd", boat, msg.angular.z, self.frame))

    def publish(self, rewards=(-1.0, 0.0, 0.0), state_of=None, skip=(), teacher_yaw=0.0, lose=()):
        """One frame in the graph's order: the sim's reward and odom, then perception's state.

        ``skip`` boats send nothing; ``lose`` holds (boat, topic) pairs whose message is lost."""
        stamp = frame_stamp(self.frame, 40.0)
        for k, b in enumerate(BOATS):
            if b in skip:
                continue
            state, reward, odom = self.pubs[b]
            x = self.rng.normal(size=D) if state_of is None or b not in state_of else state_of[b]
            if (b, "reward") not in lose:
                reward.publish(Float32(data=float(rewards[k])))
            msg = Odometry()
            msg.header.stamp = stamp
            msg.twist.twist.angular.z = teacher_yaw if b == "teacher" else 0.0
            if (b, "odom") not in lose:
                odom.publish(msg)
            if (b, "state") not in lose:
                state.publish(Float32MultiArray(data=[float(v) for v in x]))

    def frame_answered(self, timeout_s=10.0, **kwargs):
        """Publish one frame and wait until both robots got their command for it."""
        before = {b: len(c) for b, c in self.cmds.items()}
        self.publish(**kwargs)
        spin_until(self.executor, lambda: all(len(self.cmds[b]) > before[b] for b in self.cmds), timeout_s,
                   f"commands for frame {self.frame}")
        self.frame += 1


@pytest.fixture
def graph(ros_context, executor, tmp_path):
    from rclpy.node import Node

    params = [Parameter("mode", value="lockstep"), Parameter("state_size", value=D), Parameter("m", value=5),
              Parameter("teach_rounds", value=1), Parameter("anchor_steps", value=6),
              # 1 s: longer than any stall of this VM (up to about 0.25 s), so only a lost message times out.
              Parameter("missing_boat_timeout_s", value=1.0), Parameter("epsilon", value=0.5),
              Parameter("checkpoint_path", value=str(tmp_path / "agent.npz")),
              Parameter("checkpoint_interval_steps", value=5), Parameter("measure_every_steps", value=4)]
    agent = AgentNode(context=ros_context, parameter_overrides=params)
    node = Node("agent_test_harness", context=ros_context)
    executor.add_node(agent)
    executor.add_node(node)
    harness = Harness(node, executor)
    for b in BOATS:
        wait_for_count(executor, lambda b=b: node.count_subscribers(f"/{b}/odom"), 1, what=f"{b}/odom subscriber")
    for b in BOATS[1:]:
        wait_for_count(executor, lambda b=b: node.count_publishers(f"/{b}/cmd_vel"), 1, what=f"{b}/cmd_vel")
    spin_until(executor, lambda: all(c.service_is_ready() for c in agent._anchor_clients), 10.0, "services")
    try:
        yield agent, harness, node
    finally:
        agent.destroy_node()
        node.destroy_node()


def test_schedule_in_the_node_anchors_before_commanding(graph, executor):
    agent, harness, node = graph
    phases = MessageCollector(node, String, "/sail_agent/phase", LATCHED)
    phases.wait(executor, 1)  # matched before the frames start, so no phase message is missed
    harness.frame_answered()
    # Frame 0: robots anchored and teacher released before any command went out.
    first_cmd = next(k for k, e in enumerate(harness.log) if e[0] == "cmd")
    anchors = {(e[1], e[2]) for e in harness.log[:first_cmd] if e[0] == "anchor"}
    assert anchors == {("teacher", False), ("robot1", True), ("robot2", True)}
    assert harness.cmds["robot1"] == [0.0]
    # The teacher enters two targets (one round): the partition is built and the robots are released.
    for k in range(1, 12):
        harness.frame_answered(rewards=(1000.0 if k in (4, 9) else -1.0, 0.0, 0.0), teacher_yaw=DEFAULT_TURN_RATE_RADPS)
    assert agent.agent.discretiser is not None
    released = [e for e in harness.log if e[0] == "anchor" and e[2] is False and e[1] != "teacher"]
    assert {e[1] for e in released} == {"robot1", "robot2"} and all(e[3] == 9 for e in released)
    # Released robots take learned actions; every command is one of the three yaw rates.
    rates = {round(v / DEFAULT_TURN_RATE_RADPS) for b in harness.cmds for v in harness.cmds[b]}
    assert rates <= {-1, 0, 1}
    # Teach one more round, then the teacher is anchored for anchor_steps frames.
    for k in range(12, 30):
        harness.frame_answered(rewards=(1000.0 if k in (14, 19) else -1.0, -1.0, -1.0))
    assert np.count_nonzero(agent.agent.q) > 0
    spin_until(executor, lambda: len(phases.messages) >= 4, 5.0, "phase messages")
    assert [m.data for m in phases.messages][:4] == ["record", "teach", "anchor", "teach"]
    teacher = [e for e in harness.log if e[0] == "anchor" and e[1] == "teacher"]
    assert [(e[2], e[3]) for e in teacher] == [(False, 0), (True, 19), (False, 25)]


def test_malformed_and_missing_messages_never_stall_the_others(graph, executor):
    agent, harness, node = graph
    faults = MessageCollector(node, String, "/sail_agent/input_faults", LATCHED)
    faults.wait(executor, 1)
    harness.frame_answered()
    harness.frame_answered(state_of={"robot2": np.zeros(D + 3)})
    harness.frame_answered(state_of={"robot1": np.array([np.nan] * D)})
    harness.frame_answered(skip=("robot2",))  # silent boat: the wall-clock timeout lets the frame go on
    harness.frame_answered()
    assert agent.agent.step_count == 5
    spin_until(executor, lambda: faults.messages and len(json.loads(faults.messages[-1].data)) == 4, 5.0, "faults")
    counts = json.loads(faults.messages[-1].data)
    # A dropped message leaves its boat out of that frame, which is counted too.
    assert counts == {f"robot2/state:length {D + 3}, expected {D}": 1, "robot1/state:non-finite value": 1,
                      "frame:went on without robot2": 2, "frame:went on without robot1": 1}
    # A late message of the silent boat's frame is discarded, not paired with a newer frame.
    harness.frame -= 1
    harness.publish()
    harness.frame += 1
    harness.frame_answered()
    assert agent.agent.step_count == 6


def test_checkpoint_interval_service_shutdown_and_resume(graph, executor, ros_context, tmp_path):
    agent, harness, node = graph
    for _ in range(12):
        harness.frame_answered(rewards=(1000.0, 0.0, 0.0))
    assert SharedAgent.load(tmp_path / "agent.npz").step_count == 10  # the interval: every 5 frames
    client = node.create_client(Trigger, "/sail_agent/save_checkpoint")
    spin_until(executor, client.service_is_ready, 10.0, "save_checkpoint service")
    future = client.call_async(Trigger.Request())
    spin_until(executor, future.done, 10.0, "save_checkpoint response")
    assert future.result().success, future.result().message
    saved = SharedAgent.load(tmp_path / "agent.npz")
    assert saved.step_count == 12 and saved.phase is Phase.ANCHOR  # record to 5, teach to 7, anchor 6 steps
    np.testing.assert_array_equal(saved.q, agent.agent.q)
    resumed = AgentNode(context=ros_context, namespace="other", parameter_overrides=[
        Parameter("mode", value="lockstep"), Parameter("state_size", value=D), Parameter("m", value=5),
        Parameter("teach_rounds", value=1), Parameter("anchor_steps", value=6), Parameter("epsilon", value=0.5),
        Parameter("missing_boat_timeout_s", value=1.0), Parameter("resume", value=True),
        Parameter("measure_every_steps", value=4),
        Parameter("checkpoint_path", value=str(tmp_path / "agent.npz"))])
    try:
        assert resumed.agent.step_count == 12
        np.testing.assert_array_equal(resumed.agent.q, agent.agent.q)
    finally:
        resumed.destroy_node()
    # On shutdown: a last checkpoint and straight-ahead commands for every robot.
    harness.frame_answered(rewards=(1000.0, 0.0, 0.0))
    before = {b: len(c) for b, c in harness.cmds.items()}
    agent.on_shutdown()
    assert SharedAgent.load(tmp_path / "agent.npz").step_count == 13
    spin_until(executor, lambda: all(len(harness.cmds[b]) > before[b] for b in harness.cmds), 5.0, "last commands")
    assert all(harness.cmds[b][-1] == 0.0 for b in harness.cmds)


def test_mismatched_checkpoint_refuses_to_start(ros_context, tmp_path):
    from rclpy.exceptions import InvalidParameterValueException
    from sail_agent.core import AgentConfig

    path = tmp_path / "agent.npz"
    SharedAgent(AgentConfig(m=7), BOATS, ["teacher"], D).save(path)
    before = path.read_bytes()
    with pytest.raises(InvalidParameterValueException, match="m = 7 in the file, 5 expected"):
        AgentNode(context=ros_context, parameter_overrides=[
            Parameter("state_size", value=D), Parameter("m", value=5), Parameter("resume", value=True),
            Parameter("checkpoint_path", value=str(path))])
    assert path.read_bytes() == before
    with pytest.raises(InvalidParameterValueException, match="alpha"):
        AgentNode(context=ros_context, parameter_overrides=[Parameter("alpha", value=2.0)])


def test_summed_reward_topic(graph, executor):
    agent, harness, node = graph
    rewards = MessageCollector(node, Float64MultiArray, "/sail_agent/summed_reward", LATCHED)
    spin_until(executor, lambda: rewards.subscription.get_publisher_count() >= 1, 10.0, "summed_reward matched")
    for k in range(8):
        harness.frame_answered(rewards=(float(k), -1.0, 2.0))
    spin_until(executor, lambda: len(rewards.messages) >= 2, 5.0, "summed reward messages")
    assert [list(m.data) for m in rewards.messages] == [[4.0, 0 + 1 + 2 + 3 + 4.0], [8.0, 4 + 5 + 6 + 7 + 4.0]]


def test_config_file_lists_every_parameter_with_its_default():
    from pathlib import Path

    from sail_agent.nodes.agent_node import SPECS
    import yaml

    path = Path(__file__).resolve().parents[1] / "config" / "agent.yaml"
    values = yaml.safe_load(path.read_text())["sail_agent"]["ros__parameters"]
    assert list(values) == [s.name for s in SPECS]
    for spec in SPECS:
        assert values[spec.name] == spec.default, spec.name


def test_realtime_pairing_recovers_after_each_lost_message(ros_context, executor):
    """Best-effort streams lose messages: only the frame that lost one goes without its boat.

    Frames go out on the realtime schedule, one per 1/40 s, whatever the agent answers. Pairing by
    arrival needs a frame's messages handled within pairing_window_s; this VM stalls every process
    for 25-140 ms about once a second (bench/bench_graph.py measures it), so an attempt during which
    this loop stalled longer than STALL_S is repeated, not judged."""
    from rclpy.node import Node
    from sail_common.qos import SENSOR

    STALL_S, ATTEMPTS = 0.008, 10  # 8 ms: well inside the 12.5 ms window
    agent = AgentNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="realtime"), Parameter("state_size", value=D), Parameter("m", value=5),
        Parameter("missing_boat_timeout_s", value=0.3)])
    node = Node("agent_realtime_harness", context=ros_context)
    executor.add_node(agent)
    executor.add_node(node)
    longest_gap_s = 0.0

    def realtime_frame(**kwargs):
        nonlocal longest_gap_s
        last = time.monotonic()
        harness.publish(**kwargs)
        harness.frame += 1
        next_frame = last + 1.0 / 40.0
        while last < next_frame:
            executor.spin_once(timeout_sec=0.005)
            now = time.monotonic()
            longest_gap_s = max(longest_gap_s, now - last)
            last = now

    try:
        harness = Harness(node, executor, qos=SENSOR)
        faults = MessageCollector(node, String, "/sail_agent/input_faults", LATCHED)
        for b in BOATS:
            wait_for_count(executor, lambda b=b: node.count_subscribers(f"/{b}/state"), 1, what=f"{b}/state")
        spin_until(executor, lambda: all(c.service_is_ready() for c in agent._anchor_clients), 10.0, "services")
        # Best effort drops what is sent before the reader has matched: run until frames arrive whole.
        deadline = time.monotonic() + 10.0
        while agent.agent.step_count < 3 or agent.faults.total and agent.agent.step_count < 40:
            assert time.monotonic() < deadline, "no frame reached the agent whole"
            realtime_frame()
        stalls = []
        for _ in range(ATTEMPTS):
            for _ in range(3):
                realtime_frame()
            spin_until(executor, lambda: not agent._frames, 5.0, "the frames before the attempt")
            start, before = agent.agent.step_count, agent.faults.counts
            longest_gap_s = 0.0
            realtime_frame(lose=[("robot1", "reward")])
            realtime_frame(lose=[("robot2", "odom")])
            realtime_frame(lose=[("teacher", "state")])
            for _ in range(5):
                realtime_frame()
            spin_until(executor, lambda start=start: agent.agent.step_count == start + 8, 5.0, "every frame stepped")
            new = {k: v - before.get(k, 0) for k, v in agent.faults.counts.items() if v != before.get(k, 0)}
            if longest_gap_s <= STALL_S:
                break
            stalls.append(round(longest_gap_s * 1e3, 1))
        else:
            pytest.fail(f"this loop stalled in each of {ATTEMPTS} attempts (longest gaps, ms: {stalls})")
        assert new == {"frame:went on without robot1": 1, "frame:went on without robot2": 1,
                       "frame:went on without teacher": 1}, f"after stalled attempts {stalls}"
        spin_until(executor, lambda: faults.messages and json.loads(faults.messages[-1].data) == agent.faults.counts,
                   5.0, "the published counts")
    finally:
        for n in (agent, node):
            executor.remove_node(n)
            n.destroy_node()


def test_lockstep_pairing_recovers_from_a_lost_message(graph, executor):
    """A state lost (say at start-up, before perception matched) costs its boat that frame only."""
    agent, harness, node = graph
    harness.frame_answered()
    harness.frame_answered(lose=[("robot1", "state")])  # goes on after missing_boat_timeout_s
    harness.frame_answered(lose=[("robot2", "reward"), ("robot2", "odom")])
    for _ in range(4):
        harness.frame_answered()  # whole again: a frame that waited out the timeout would be counted below
    assert agent.agent.step_count == 7
    assert agent.faults.counts == {"frame:went on without robot1": 1, "frame:went on without robot2": 1}
