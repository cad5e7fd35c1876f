"""The whole graph in lockstep: in one process on one executor, and one process per node.

sim_node, a perception_node per boat, agent_node and autopilot_node as the teacher, for at
least 5,000 frames: the teacher completes rounds, the robots are released after its first
round, every frame reaches the agent whole (state, reward and odom of every boat), the robots'
commands reach the sim (no lockstep timeout), the robots move and Q changes; in one process, no numba
kernel is typed anew once frame 0 is out (every node compiled its kernels before it listened).
"""

from dataclasses import replace
import json

from geometry_msgs.msg import TwistStamped
import numpy as np
import pytest
from rclpy.node import Node
from sail_agent.core import SharedAgent
from sail_bringup.graph import InProcessGraph, ProcessGraph
from sail_bringup.monitor import Monitor
from sail_bringup.scenario import GraphConfig, graph_specs
from sail_common.clock import frame_of, frame_stamp, stamp_ns
from sail_common.qos import COMMAND, LATCHED
from sail_common.testing import MessageCollector, spin_until
from std_msgs.msg import String

from tests.graph_helpers import KernelsAtFrameZero

FRAMES = 5_000
BOATS = ["teacher", "robot1", "robot2"]
ROBOTS = BOATS[1:]


def graph_config(tmp_path) -> GraphConfig:
    # Timeouts above any process stall: a frame that goes on without a boat would fail the test.
    return replace(GraphConfig(), m=50, seed=3, checkpoint_path=str(tmp_path / "agent.npz"),
                   checkpoint_interval_steps=0, measure_every_steps=1_000, lockstep_timeout_s=5.0,
                   agent_parameters=(("missing_boat_timeout_s", 5.0),))


class Watch:
    """What the test observes from outside the nodes: phases, faults, robot commands, tracks."""

    def __init__(self, node: Node, monitor: Monitor):
        self.monitor = monitor
        self.phases = MessageCollector(node, String, "/sail_agent/phase", LATCHED)
        self.agent_faults = MessageCollector(node, String, "/sail_agent/input_faults", LATCHED)
        self.sim_faults = MessageCollector(node, String, "/sail_sim/input_faults", LATCHED)
        self.commands = {r: MessageCollector(node, TwistStamped, f"/{r}/cmd_vel", COMMAND) for r in ROBOTS}

    def latest_counts(self, collector) -> dict:
        return json.loads(collector.messages[-1].data) if collector.messages else {}

    def check(self) -> None:
        m = self.monitor
        rate_hz = m.world.description.frame_rate_hz
        assert m.frame >= FRAMES
        assert m.rounds["teacher"] >= 2, m.rounds
        phases = [msg.data for msg in self.phases.messages]
        assert phases[:2] == ["record", "teach"], phases
        # The robots are released when the teacher's first round ends (about 1,000-2,000 frames).
        released_at = next(frame for frame, phase in m.phase_changes if phase == "teach")
        assert 800 < released_at < 3_000, m.phase_changes
        assert m.contacts["teacher"] == 0
        # Every frame reached the agent whole, and every robot answered every frame in time: the sim
        # counts each frame it had to step without an answer (this observer's own copy of the commands
        # may fall behind on a loaded machine, so it is not the measure).
        assert self.latest_counts(self.agent_faults) == {}
        assert self.latest_counts(self.sim_faults) == {}
        for r in ROBOTS:
            turn = round(m.world.description.turn_rate_radps, 6)
            rates = {round(c.twist.angular.z, 6) for c in self.commands[r].messages}
            assert rates <= {0.0, turn, -turn}
            assert len(rates) == 3, f"{r} never used all three actions"
            # Each command answers one frame, once: its stamp is that frame's, and frames only go forward.
            stamps = [stamp_ns(c.header.stamp) for c in self.commands[r].messages]
            frames = [frame_of(s, rate_hz) for s in stamps]
            assert [stamp_ns(frame_stamp(k, rate_hz)) for k in frames] == stamps, f"{r}: a stamp of no frame"
            assert np.all(np.diff(frames) > 0), f"{r}: a frame answered twice or out of order"
            start = np.array(m.tracks[r][0])
            assert max(np.hypot(*(np.array(p) - start)) for p in m.tracks[r]) > 10.0, f"{r} did not move"


@pytest.mark.slow
def test_full_graph_in_one_process(ros_context, tmp_path):
    cfg = graph_config(tmp_path)
    graph = InProcessGraph(graph_specs(cfg), ros_context)
    probe = Node("probe", context=ros_context)
    monitor = Monitor(BOATS, "teacher", context=ros_context)
    graph.executor.add_node(probe)
    graph.executor.add_node(monitor)
    watch = Watch(probe, monitor)
    try:
        agent = graph.nodes["agent_node"]
        kernels = KernelsAtFrameZero(graph.nodes["sim_node"])
        spin_until(graph.executor, lambda: agent.agent is not None and agent.agent.step_count >= FRAMES, 300.0,
                   f"{FRAMES} frames")  # the agent is made once the world description came
        spin_until(graph.executor, lambda: monitor.frame >= FRAMES and watch.agent_faults.messages
                   and watch.sim_faults.messages, 10.0, "the monitor and the fault topics")
        watch.check()
        assert np.count_nonzero(agent.agent.q) > 0
        assert kernels.typed_since() == {}  # every node compiled its kernels before frame 0
    finally:
        graph.executor.remove_node(monitor)
        graph.executor.remove_node(probe)
        graph.destroy()
        monitor.destroy_node()
        probe.destroy_node()


@pytest.mark.slow
def test_full_graph_one_process_per_node(colcon_install, ros_context, executor, tmp_path):
    cfg = graph_config(tmp_path)
    specs = graph_specs(cfg)
    processes = ProcessGraph(specs, tmp_path / "logs", env=colcon_install.env,
                             prefix_of={s.package: colcon_install.install / s.package for s in specs})
    probe = Node("probe", context=ros_context)
    monitor = Monitor(BOATS, "teacher", context=ros_context)
    executor.add_node(probe)
    executor.add_node(monitor)
    watch = Watch(probe, monitor)
    try:
        for spec in specs:
            assert str(processes.executable(spec)).startswith(str(colcon_install.install))
        spin_until(executor, lambda: monitor.frame >= FRAMES, 400.0, f"{FRAMES} frames")
        spin_until(executor, lambda: watch.agent_faults.messages and watch.sim_faults.messages, 10.0,
                   "the fault topics")
        assert processes.dead() == []
        watch.check()
    finally:
        codes = processes.stop()
        executor.remove_node(monitor)
        executor.remove_node(probe)
    assert codes == dict.fromkeys(codes, 0), {k: processes.log_text(k)[-2000:] for k, c in codes.items() if c}
    # The agent wrote its checkpoint on shutdown: Q has learned.
    saved = SharedAgent.load(tmp_path / "agent.npz")
    assert saved.step_count >= FRAMES
    assert np.count_nonzero(saved.q) > 0
