"""agent_node with the real sim_node, three perception_nodes and autopilot_node in one executor.

Every node takes the world from the sim's /world_description. sail_teleop's scripted tacking
teacher (autopilot_node) drives /teacher/cmd_vel. In lockstep the teacher's first round is
recorded, the partition is built, the robots are released through /<boat>/set_anchored, they
move, and Q changes; the sim's frames and the agent's steps stay in step.
"""

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_agent.core import Phase
from sail_agent.nodes.agent_node import AgentNode
from sail_common.clock import stamp_ns
from sail_common.qos import COMMAND, LATCHED, LOCKSTEP
from sail_common.testing import MessageCollector, spin_until
from sail_perception.nodes.perception_node import PerceptionNode
from sail_sim.nodes.sim_node import SimNode
from sail_teleop.nodes.autopilot_node import AutopilotNode
from std_msgs.msg import String

BOATS = ["teacher", "robot1", "robot2"]


class PoseProbe(Node):
    """Records every boat's position from its odom."""

    def __init__(self, **kwargs):
        super().__init__("test_pose_probe", **kwargs)
        self.poses = {b: [] for b in BOATS}
        for b in BOATS:
            self.create_subscription(Odometry, f"/{b}/odom", lambda m, b=b: self._on_odom(b, m), LOCKSTEP)

    def _on_odom(self, boat, msg):
        p = msg.pose.pose.position
        self.poses[boat].append((p.x, p.y))


@pytest.fixture
def graph(ros_context, executor):
    lockstep = Parameter("mode", value="lockstep")
    sim = SimNode(context=ros_context, parameter_overrides=[lockstep, Parameter("lockstep_timeout", value=5.0)])
    perception = [PerceptionNode(context=ros_context, namespace=b, parameter_overrides=[lockstep]) for b in BOATS]
    agent = AgentNode(context=ros_context, parameter_overrides=[
        lockstep, Parameter("m", value=30), Parameter("teach_rounds", value=10), Parameter("seed", value=2),
        Parameter("missing_boat_timeout_s", value=2.0)])
    autopilot = AutopilotNode(context=ros_context, parameter_overrides=[lockstep])
    teacher = PoseProbe(context=ros_context)
    nodes = [sim, *perception, agent, autopilot, teacher]
    for node in nodes:
        executor.add_node(node)
    try:
        yield sim, agent, teacher
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()


@pytest.mark.slow
def test_robots_are_released_after_the_first_round_move_and_learn(graph, executor):
    sim, agent, teacher = graph
    phases = MessageCollector(teacher, String, "/sail_agent/phase", LATCHED)
    phases.wait(executor, 1, timeout_s=20.0)
    spin_until(executor, lambda: agent.agent.phase is Phase.TEACH, 240.0, "the teacher's first round")
    released_at = agent.agent.step_count
    assert 800 < released_at < 2500
    robots_before = {b: teacher.poses[b][-1] for b in BOATS[1:]}
    assert all(np.allclose(teacher.poses[b][0], teacher.poses[b][-1]) for b in BOATS[1:]), "robots moved while anchored"
    q_at_release = agent.agent.q.copy()
    assert not q_at_release.any()
    spin_until(executor, lambda: agent.agent.step_count >= released_at + 300, 120.0, "300 frames after release")
    for b in BOATS[1:]:
        assert np.hypot(*np.subtract(teacher.poses[b][-1], robots_before[b])) > 5.0, f"{b} did not move"
    assert np.count_nonzero(agent.agent.q) > 0
    assert [m.data for m in phases.messages] == ["record", "teach"]
    # Every frame the sim published reached the agent complete: no boat was ever missing.
    assert agent.faults.total == 0
    assert len(teacher.poses["teacher"]) - agent.agent.step_count in (0, 1)


def test_realtime_mode_follows_the_frames(ros_context, executor):
    realtime = Parameter("mode", value="realtime")
    sim = SimNode(context=ros_context, parameter_overrides=[realtime])
    perception = [PerceptionNode(context=ros_context, namespace=b, parameter_overrides=[realtime]) for b in BOATS]
    agent = AgentNode(context=ros_context, parameter_overrides=[realtime, Parameter("m", value=30)])
    probe = Node("realtime_probe", context=ros_context)
    commands = MessageCollector(probe, TwistStamped, "/robot1/cmd_vel", COMMAND)
    nodes = [sim, *perception, agent, probe]
    for node in nodes:
        executor.add_node(node)
    try:
        spin_until(executor, lambda: agent.agent is not None and agent.agent.step_count >= 40, 30.0,
                   "40 realtime frames")
        commands.wait(executor, 20)
        assert agent.agent.phase is Phase.RECORD
        # No message was malformed and no frame mispaired; best effort may lose a message (its boat then
        # misses that frame, and the message may come late), most of all before every reader has matched.
        malformed = {k: v for k, v in agent.faults.counts.items()
                     if not (k.startswith("frame:went on without") or k.endswith(":late"))}
        assert malformed == {}
        assert sum(agent.faults.counts.values()) <= agent.agent.step_count // 4, agent.faults.counts
        stamps = [stamp_ns(m.header.stamp) for m in commands.messages]
        assert stamps == sorted(set(stamps)), "one command per frame, each stamped with its frame"
        assert np.all(sim.world.anchored[1:]) and not sim.world.anchored[0]
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
