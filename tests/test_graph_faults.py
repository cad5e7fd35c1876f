"""Faults of the whole graph (issue 8): malformed input on every topic, and an agent killed mid-run.

- Malformed messages (in process, lockstep, the standard graph of ``sail_bringup.scenario``): at least
  10,000 of them on every input topic of every node while the graph runs; no node raises, every node
  goes on answering, and every node's ``~/input_faults`` JSON holds exactly what was sent of each kind.
- A malformed cmd_vel must not shift a boat's later commands by a frame (sim_node does not take it for
  the boat's lockstep answer).
- SIGKILL (one process per node, from the colcon install): the agent process is killed in lockstep;
  the sim logs the timeout and goes on; the agent restarted with ``resume`` continues from its
  checkpoint and the robots move again.
"""

from __future__ import annotations

from dataclasses import replace
import math
import signal

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import pytest
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sail_agent.core import Phase, SharedAgent
from sail_bringup.graph import InProcessGraph, NodeSpec
from sail_bringup.scenario import GraphConfig, graph_specs
from sail_common.clock import frame_stamp, stamp_ns
from sail_common.qos import COMMAND, LATCHED, LOCKSTEP, SENSOR
from sail_common.testing import spin_until
from std_msgs.msg import String
from std_srvs.srv import Trigger

from tests.graph_helpers import (
    AGENT,
    AUTOPILOT,
    SIM,
    FaultWatch,
    Injector,
    perception_node,
    start_sim_last,
    topic_leaf,
)

MALFORMED_TOTAL = 10_000
# Per boat and frame: scans of both kinds twice, the wind once, and one state-reward-odom triple for the agent
# (the agent pairs its three streams by order, so they are sent together, in a frame's quiet moment, below).
PER_BOAT_LEAVES = ("scan/target", "scan/target", "scan/boundary", "scan/boundary", "apparent_wind",
                   "state", "reward", "odom")
FRAME_RATE_HZ = 40.0


def with_parameters(specs: list[NodeSpec], executable: str, **parameters) -> list[NodeSpec]:
    """``specs`` with extra parameters for one executable's node."""
    return [replace(s, parameters={**s.parameters, **parameters}) if s.executable == executable else s
            for s in specs]


def yaw_of(msg: Odometry) -> float:
    q = msg.pose.pose.orientation
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class CommandLedger:
    """A robot's commands and the yaw rates the sim applied, to check that lockstep kept them in step."""

    def __init__(self, node: Node, boat: str):
        self.commands: list[float] = []
        self.applied: list[float] = []  # odom twist.angular.z of frames 1, 2, ... (the rate applied before it)
        node.create_subscription(Twist, f"/{boat}/cmd_vel", self._on_cmd, COMMAND)
        node.create_subscription(Odometry, f"/{boat}/odom", self._on_odom, LOCKSTEP)

    def _on_cmd(self, msg: Twist) -> None:
        if math.isfinite(msg.angular.z):  # not the injector's own
            self.commands.append(msg.angular.z)

    def _on_odom(self, msg: Odometry) -> None:
        if stamp_ns(msg.header.stamp) > 0:  # not the injector's own (stamp 0) nor frame 0
            self.applied.append(msg.twist.twist.angular.z)

    def mismatches(self, offset: int, first: int, last: int | None = None) -> list[int]:
        """Commands k in [first, last) that differ from the rate applied ``offset`` frames later than paired."""
        last = len(self.commands) if last is None else last
        ks = [k for k in range(first, last) if 0 <= k + offset < len(self.applied)]
        return [k for k in ks if not math.isclose(self.commands[k], self.applied[k + offset], abs_tol=1e-9)]

    def offset(self, first: int, last: int) -> int:
        """The one pairing of commands with applied rates that holds for every command in [first, last): the
        subscriptions may have started a frame or two apart."""
        fits = [d for d in range(-3, 4) if not self.mismatches(d, first, last)]
        assert len(fits) == 1, f"no unique pairing of commands with applied rates: {fits}"
        return fits[0]


@pytest.fixture
def inprocess_graph(ros_context):
    """The standard lockstep graph in this process; timeouts long enough that a busy machine never trips them."""
    cfg = GraphConfig(m=30, lockstep_timeout_s=10.0)
    specs = with_parameters(graph_specs(cfg), "agent_node", missing_boat_timeout_s=10.0)
    graph = InProcessGraph(specs, ros_context)
    try:
        yield cfg, graph
    finally:
        graph.destroy()


def test_malformed_messages_on_every_input_topic_are_dropped_and_counted_exactly(ros_context, inprocess_graph):
    cfg, graph = inprocess_graph
    executor = graph.executor
    sim, agent, autopilot = graph.nodes["sim_node"], graph.nodes["agent_node"], graph.nodes["autopilot_node"]
    perceptions = {b: graph.nodes[f"perception_node_{b}"] for b in cfg.boats}
    robots = [b for b in cfg.boats if b != cfg.teacher_boat]
    injector = Injector(cfg.boats, cfg.teacher_boat, context=ros_context)
    counted = {SIM: sim, AGENT: agent, AUTOPILOT: autopilot, **{perception_node(b): perceptions[b] for b in cfg.boats}}
    watch = FaultWatch(injector, counted)
    ledgers = {b: CommandLedger(injector, b) for b in robots}
    executor.add_node(injector)
    try:
        # Every injector publisher reaches its node (the injector's own ledgers subscribe cmd_vel and odom too).
        own = {"cmd_vel": 1, "odom": 1}
        for topic in injector.topics():
            boat, leaf = topic.split("/")[1], topic_leaf(topic)
            wanted = 1 + (leaf == "odom" and boat == cfg.teacher_boat) + (own.get(leaf, 0) if boat in robots else 0)
            spin_until(executor, lambda t=topic, n=wanted: injector.subscriber_count(t) >= n, 20.0,
                       f"{wanted} subscribers of {topic}")
        spin_until(executor, lambda: agent.agent.phase is Phase.TEACH, 60.0, "the teacher's first round")
        released = {b: len(ledger.commands) for b, ledger in ledgers.items()}
        spin_until(executor, lambda: all(len(ledgers[b].commands) >= released[b] + 400 for b in robots), 30.0,
                   "400 frames of the robots sailing")
        # The robots' commands are applied in the frame they answer (a reference before the injection).
        pairing = {b: ledgers[b].offset(released[b] + 50, len(ledgers[b].commands)) for b in robots}
        frames_before = sim.world.frame
        states_before = {b: p.states_published for b, p in perceptions.items()}
        first_checked = {b: len(ledger.commands) for b, ledger in ledgers.items()}

        # Inject in the quiet moment right after the agent has stepped a frame: the sim has not yet published
        # the next one, so the malformed state-reward-odom triples reach the agent's per-topic queues ahead of
        # any real message and pair with each other (their stamp 0 gets them discarded whole).
        # A malformed cmd_vel is no lockstep answer, so it may go to every boat at any time.
        cmd_rounds = 0
        while injector.sent < MALFORMED_TOTAL:
            step = agent.agent.step_count
            spin_until(executor, lambda s=step: agent.agent.step_count != s, 20.0, "the agent's next step")
            stamp = frame_stamp(sim.world.frame, FRAME_RATE_HZ)  # valid-looking: the current frame's
            for boat in cfg.boats:
                for leaf in PER_BOAT_LEAVES:
                    injector.send(f"/{boat}/{leaf}", stamp)
            injector.send("/wind", stamp)
            for boat in cfg.boats:
                injector.send(f"/{boat}/cmd_vel", stamp)
            cmd_rounds += 1
            # Pace on the nodes' own counts: nothing waits in a subscription queue that could overflow.
            spin_until(executor, lambda: all(counted[n].faults.counts == injector.expected_counts(n)
                                             for n in counted), 20.0, "the nodes to count the last batch")
        sent_at = sim.world.frame

        # Every node goes on: frames advance, every perception publishes states, the agent steps.
        spin_until(executor, lambda: sim.world.frame >= sent_at + 200, 30.0, "200 frames after the injection")
        assert all(p.states_published >= states_before[b] + (sim.world.frame - frames_before) - 2
                   for b, p in perceptions.items()), "a perception node missed frames"
        assert sim.lockstep_timeouts == 0
        assert abs(sim.world.frame - agent.agent.step_count) <= 1, "the sim ran ahead of the agent"
        # Exactly what was sent, of each kind, on every node's ~/input_faults (and nothing else: no frame went on
        # without a boat, no lockstep timeout, no incomplete triple).
        spin_until(executor, lambda: all(watch.counts(n) == injector.expected_counts(n) for n in counted), 10.0,
                   "every ~/input_faults to report the counts")
        for name in counted:
            assert watch.counts(name) == injector.expected_counts(name), name
        assert injector.sent >= MALFORMED_TOTAL
        assert set(injector.sent_by_topic) == set(injector.topics())
        assert sum(sum(c.values()) for c in injector.expected.values()) == injector.sent + injector.sent_by_topic[
            f"/{cfg.teacher_boat}/odom"]  # a teacher odom is dropped twice: by the agent and by the autopilot
        # The robots' commands were applied in the frame they answered, before, during and after the injection.
        for robot in robots:
            ledger = ledgers[robot]
            assert len(ledger.commands) > first_checked[robot] + cmd_rounds
            assert ledger.mismatches(pairing[robot], released[robot] + 50) == [], robot
    finally:
        executor.remove_node(injector)
        injector.destroy_node()


def test_a_malformed_command_leaves_the_boats_later_commands_in_their_frames(ros_context, inprocess_graph):
    cfg, graph = inprocess_graph
    executor = graph.executor
    sim, agent = graph.nodes["sim_node"], graph.nodes["agent_node"]
    robots = [b for b in cfg.boats if b != cfg.teacher_boat]
    injector = Injector(cfg.boats, cfg.teacher_boat, context=ros_context)
    ledgers = {b: CommandLedger(injector, b) for b in robots}
    executor.add_node(injector)
    try:
        for b in robots:
            spin_until(executor, lambda b=b: injector.subscriber_count(f"/{b}/cmd_vel") >= 2, 20.0, "the sim")
        spin_until(executor, lambda: agent.agent.phase is Phase.TEACH, 60.0, "the teacher's first round")
        released = {b: len(ledgers[b].commands) for b in robots}
        spin_until(executor, lambda: all(len(ledgers[b].commands) >= released[b] + 400 for b in robots), 30.0,
                   "400 frames of the robots sailing")
        pairing = {b: ledgers[b].offset(released[b] + 50, len(ledgers[b].commands)) for b in robots}
        for boat in robots:  # one malformed command each, 200 frames apart
            step = agent.agent.step_count
            spin_until(executor, lambda s=step: agent.agent.step_count != s, 20.0, "the agent's next step")
            injector.send(f"/{boat}/cmd_vel", frame_stamp(sim.world.frame, FRAME_RATE_HZ))
            frame = sim.world.frame
            spin_until(executor, lambda f=frame: sim.world.frame >= f + 200, 30.0, "200 frames")
        assert sim.faults.counts == injector.expected_counts(SIM)
        late = {b: len(ledgers[b].mismatches(pairing[b], released[b] + 50)) for b in robots}
        assert late == dict.fromkeys(robots, 0), f"commands applied a frame late: {late}"
    finally:
        executor.remove_node(injector)
        injector.destroy_node()

class GraphProbe:
    """What the test watches of a running graph: the sim clock's frame, the agent's phase, the boats' poses."""

    def __init__(self, node: Node, boats: list[str]):
        self.frame = -1
        self.phases: list[str] = []
        self.poses: dict[str, tuple[float, float] | None] = dict.fromkeys(boats)
        node.create_subscription(Clock, "/clock", self._on_clock, SENSOR)
        node.create_subscription(String, f"{AGENT}/phase", lambda m: self.phases.append(m.data), LATCHED)
        for b in boats:
            node.create_subscription(Odometry, f"/{b}/odom", lambda m, b=b: self._on_odom(b, m), SENSOR)

    def _on_clock(self, msg: Clock) -> None:
        self.frame = max(self.frame, round(stamp_ns(msg.clock) * FRAME_RATE_HZ / 1e9))

    def _on_odom(self, boat: str, msg: Odometry) -> None:
        self.poses[boat] = (msg.pose.pose.position.x, msg.pose.pose.position.y)

    def moved(self, since: dict[str, tuple[float, float]], boat: str) -> float:
        """Metres ``boat`` has moved since the poses ``since``."""
        return math.dist(self.poses[boat], since[boat])


def checkpoint_step(path) -> tuple[int, Phase]:
    """Step count and phase of the agent's checkpoint file."""
    agent = SharedAgent.load(path)
    return agent.step_count, agent.phase


def test_agent_killed_in_lockstep_the_sim_goes_on_and_the_restarted_agent_resumes(
        colcon_install, ros_context, executor, tmp_path):
    checkpoint = tmp_path / "agent_checkpoint.npz"
    # lockstep_timeout also bounds how long the sim waits for its listeners before frame 0: 3 s is enough on a
    # busy machine, and still short enough to see the sim go on without the agent in a few frames.
    cfg = GraphConfig(m=30, checkpoint_path=str(checkpoint), checkpoint_interval_steps=200, lockstep_timeout_s=3.0)
    specs = graph_specs(cfg)
    robots = [b for b in cfg.boats if b != cfg.teacher_boat]
    prefix_of = {s.package: colcon_install.install / s.package for s in specs}
    probe_node = Node("kill_probe", context=ros_context)
    executor.add_node(probe_node)
    probe = GraphProbe(probe_node, list(cfg.boats))
    faults = FaultWatch(probe_node, [SIM, AGENT])
    timeout_key = f"{robots[0]}/cmd_vel:no answer within lockstep_timeout"
    graph = start_sim_last(specs, tmp_path / "logs", probe_node, executor, cfg.boats, cfg.teacher_boat,
                           env=colcon_install.env, prefix_of=prefix_of)
    try:
        def alive():
            assert not graph.dead(), f"node processes ended: {graph.dead()}"
            incomplete = {k: v for k, v in faults.counts(AGENT).items() if k.startswith("frame:")}
            assert sum(incomplete.values()) < 20, f"the agent is out of step with the sim: {incomplete}"
            return True

        # The robots are released after the teacher's first round; wait for a checkpoint written after that.
        spin_until(executor, lambda: alive() and "teach" in probe.phases, 180.0, "the teacher's first round")
        spin_until(executor, lambda: checkpoint.is_file() and checkpoint_step(checkpoint)[1] is Phase.TEACH, 60.0,
                   "a checkpoint of the teaching phase")
        saved_step, _ = checkpoint_step(checkpoint)

        graph.kill("agent_node", signal.SIGKILL)
        frame_at_kill = probe.frame
        poses_at_kill = dict(probe.poses)
        # The sim times out on the robots' answers and goes on, the robots sailing on their last commands.
        spin_until(executor, lambda: faults.counts(SIM).get(timeout_key, 0) >= 2
                   and probe.frame >= frame_at_kill + 2, 30.0, "the sim to time out on the robots and go on")
        assert "lockstep: no answer from ['robot1', 'robot2']" in graph.log_text("sim_node")
        assert all(probe.moved(poses_at_kill, b) > 0.0 for b in robots), "a robot stood still without its agent"
        assert checkpoint_step(checkpoint)[0] == saved_step  # SIGKILL wrote nothing

        # The same NodeSpec with resume: the agent loads its checkpoint and the lockstep runs again at full speed.
        restart = next(s for s in graph_specs(replace(cfg, resume=True)) if s.executable == "agent_node")
        graph.start(restart)
        faults.latest.pop(AGENT, None)  # the new agent's counts start from zero
        spin_until(executor, lambda: alive() and f"resumed from {checkpoint} at step {saved_step}"
                   in graph.log_text("agent_node"), 60.0, "the agent to resume from its checkpoint")
        timeouts_at_restart = faults.counts(SIM).get(timeout_key, 0)
        frame_at_restart = probe.frame
        poses_at_restart = dict(probe.poses)
        # 400 frames would take 1,200 s on timeouts alone: the agent answers again.
        spin_until(executor, lambda: alive() and probe.frame >= frame_at_restart + 400, 60.0,
                   "400 frames after the restart")
        assert all(probe.moved(poses_at_restart, b) > 1.0 for b in robots), "a robot did not move after the restart"
        assert faults.counts(SIM).get(timeout_key, 0) <= timeouts_at_restart + 5
        # The agent's step count went on from the checkpoint's, not from 0.
        client = probe_node.create_client(Trigger, f"{AGENT}/save_checkpoint")
        spin_until(executor, client.service_is_ready, 20.0, "the agent's save_checkpoint service")
        future = client.call_async(Trigger.Request())
        spin_until(executor, future.done, 20.0, "the checkpoint to be saved")
        assert future.result().success, future.result().message
        step, phase = checkpoint_step(checkpoint)
        assert phase is Phase.TEACH
        assert saved_step + 300 <= step <= saved_step + (probe.frame - frame_at_kill) + 5
    finally:
        graph.stop()
        executor.remove_node(probe_node)
        probe_node.destroy_node()
