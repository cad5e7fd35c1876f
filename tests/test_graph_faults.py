"""Faults of the whole graph: malformed input on every topic, and an agent killed mid-run.

- Malformed messages (in process, lockstep, the standard graph of ``sail_bringup.scenario``): at least
  10,000 of them on every input topic of every node while the graph runs; no node raises, every node
  goes on answering, and every node's ``~/input_faults`` JSON holds exactly what was sent of each kind.
- An answer the sim drops (non-finite, for a frame already stepped, for no frame) changes no boat's
  command: every robot's command is applied during the frame after the one it answers.
- SIGKILL (one process per node, from the colcon install): the agent process is killed in lockstep;
  the sim logs the timeout and goes on; the agent restarted with ``resume`` continues from its
  checkpoint and the robots move again.
"""

from __future__ import annotations

from dataclasses import replace
import math
import re
import signal

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sail_agent.core import Phase, SharedAgent
from sail_bringup.graph import InProcessGraph, NodeSpec, ProcessGraph
from sail_bringup.scenario import GraphConfig, graph_specs
from sail_common.clock import frame_of, frame_stamp, stamp_ns
from sail_common.description import WorldListener
from sail_common.qos import COMMAND, LATCHED, LOCKSTEP, SENSOR
from sail_common.testing import spin_until
from sail_sim.core.answers import LATE, UNKNOWN
from std_msgs.msg import String
from std_srvs.srv import Trigger

from tests.graph_helpers import (
    AGENT,
    AUTOPILOT,
    MALFORMED_KINDS,
    SIM,
    FaultWatch,
    Injector,
    perception_node,
    topic_leaf,
)

MALFORMED_TOTAL = 10_000
# Per boat and frame: scans of both kinds twice, the wind once, and one each of the agent's inputs.
PER_BOAT_LEAVES = ("scan/target", "scan/target", "scan/boundary", "scan/boundary", "apparent_wind",
                   "state", "reward", "odom")
# The sim's ~/input_faults key (after "<boat>/") of each kind of answer it drops, by its Answers count.
DROPPED_ANSWERS = {LATE: "cmd_vel:late answer (its frame was stepped)",
                   UNKNOWN: "cmd_vel:answer to a frame never published"}


def with_parameters(specs: list[NodeSpec], executable: str, **parameters) -> list[NodeSpec]:
    """``specs`` with extra parameters for one executable's node."""
    return [replace(s, parameters={**s.parameters, **parameters}) if s.executable == executable else s
            for s in specs]


class CommandLedger:
    """A robot's commands by the frame they answer, and the yaw rate the sim applied during each frame."""

    def __init__(self, node: Node, boat: str, rate_hz: float):
        self.rate_hz = rate_hz
        self.commands: dict[int, float] = {}  # frame answered -> yaw rate (its first answer)
        self.applied: dict[int, float] = {}  # frame k -> yaw rate applied during k - 1 -> k (odom of frame k)
        node.create_subscription(TwistStamped, f"/{boat}/cmd_vel", self._on_cmd, COMMAND)
        node.create_subscription(Odometry, f"/{boat}/odom", self._on_odom, LOCKSTEP)

    def _frame(self, stamp) -> int | None:
        """The frame of ``stamp``; None for frame 0 (the injector's) and for a stamp of no frame."""
        ns = stamp_ns(stamp)
        k = frame_of(ns, self.rate_hz)
        return k if k > 0 and stamp_ns(frame_stamp(k, self.rate_hz)) == ns else None

    def _on_cmd(self, msg: TwistStamped) -> None:
        k = self._frame(msg.header.stamp)
        if k is not None and math.isfinite(msg.twist.angular.z):  # not the injector's own
            self.commands.setdefault(k, msg.twist.angular.z)

    def _on_odom(self, msg: Odometry) -> None:
        k = self._frame(msg.header.stamp)
        if k is not None:
            self.applied[k] = msg.twist.twist.angular.z

    def paired(self, first: int) -> list[int]:
        """Frames k >= ``first`` whose command and the rate applied after it (frame k + 1) both arrived here."""
        return [k for k in sorted(self.commands) if k >= first and k + 1 in self.applied]

    def mismatches(self, first: int) -> list[int]:
        """Frames k >= ``first`` whose command is not the yaw rate applied during k -> k + 1."""
        return [k for k in self.paired(first)
                if not math.isclose(self.commands[k], self.applied[k + 1], rel_tol=0.0, abs_tol=1e-12)]


@pytest.fixture
def inprocess_graph(ros_context):
    """The standard lockstep graph in this process, past its frame 0; timeouts long enough that a busy machine
    never trips them. Past frame 0, so that a test's publishers on the boats' cmd_vel cannot stand in for a
    controller not yet subscribed at the sim's start gate (which waits for a cmd_vel publisher)."""
    cfg = GraphConfig(m=30, lockstep_timeout_s=10.0)
    specs = with_parameters(graph_specs(cfg), "agent_node", missing_boat_timeout_s=10.0)
    graph = InProcessGraph(specs, ros_context)
    try:
        sim = graph.nodes["sim_node"]
        spin_until(graph.executor, lambda: sim.world.frame >= 1, 60.0, "the graph's frame 0 answered")
        yield cfg, graph
    finally:
        graph.destroy()


def wait_for_injector_subscribers(executor, injector: Injector, cfg: GraphConfig, robots: list[str]) -> None:
    """Every injector publisher reaches its nodes (the test's own ledgers subscribe cmd_vel and odom too)."""
    own = {"cmd_vel": 1, "odom": 1}
    for topic in injector.topics():
        boat, leaf = topic.split("/")[1], topic_leaf(topic)
        wanted = 1 + (leaf == "odom" and boat == cfg.teacher_boat) + (own.get(leaf, 0) if boat in robots else 0)
        spin_until(executor, lambda t=topic, n=wanted: injector.subscriber_count(t) >= n, 20.0,
                   f"{wanted} subscribers of {topic}")


def sail_after_release(executor, agent, ledgers: dict[str, CommandLedger]) -> int:
    """Wait for the robots' release and 400 frames of their sailing; the frame checks start from then."""
    spin_until(executor, lambda: agent.agent is not None and agent.agent.phase is Phase.TEACH, 60.0,
               "the teacher's first round")  # the agent is made once the world description came
    released = max(max(ledger.commands, default=0) for ledger in ledgers.values())
    spin_until(executor, lambda: all(max(ledger.commands, default=0) >= released + 400 for ledger in ledgers.values()),
               30.0, "400 frames of the robots sailing")
    return released


def test_malformed_messages_on_every_input_topic_are_dropped_and_counted_exactly(ros_context, inprocess_graph):
    cfg, graph = inprocess_graph
    executor = graph.executor
    sim, agent, autopilot = graph.nodes["sim_node"], graph.nodes["agent_node"], graph.nodes["autopilot_node"]
    rate_hz = sim.world.config.frame_rate_hz
    perceptions = {b: graph.nodes[f"perception_node_{b}"] for b in cfg.boats}
    robots = [b for b in cfg.boats if b != cfg.teacher_boat]
    injector = Injector(cfg.boats, cfg.teacher_boat, context=ros_context)
    counted = {SIM: sim, AGENT: agent, AUTOPILOT: autopilot, **{perception_node(b): perceptions[b] for b in cfg.boats}}
    watch = FaultWatch(injector, counted)
    ledgers = {b: CommandLedger(injector, b, rate_hz) for b in robots}
    executor.add_node(injector)
    try:
        wait_for_injector_subscribers(executor, injector, cfg, robots)
        released = sail_after_release(executor, agent, ledgers)
        frames_before = sim.world.frame
        states_before = {b: p.states_published for b, p in perceptions.items()}
        first_injected = sim.world.frame

        # Pace on the agent's steps, so that the injection spreads over frames, and on the nodes' own counts,
        # so that nothing waits in a subscription queue that could overflow.
        rounds = 0
        while injector.sent < MALFORMED_TOTAL:
            step = agent.agent.step_count
            spin_until(executor, lambda s=step: agent.agent.step_count != s, 20.0, "the agent's next step")
            stamp = frame_stamp(sim.world.frame, rate_hz)  # valid-looking: the current frame's
            for boat in cfg.boats:
                for leaf in PER_BOAT_LEAVES:
                    injector.send(f"/{boat}/{leaf}", stamp)
                injector.send(f"/{boat}/cmd_vel", stamp)
            injector.send("/wind", stamp)
            rounds += 1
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
        # without a boat, no frame mispaired, no lockstep timeout).
        spin_until(executor, lambda: all(watch.counts(n) == injector.expected_counts(n) for n in counted), 10.0,
                   "every ~/input_faults to report the counts")
        for name in counted:
            assert watch.counts(name) == injector.expected_counts(name), name
        assert injector.sent >= MALFORMED_TOTAL
        assert set(injector.sent_by_kind) == {(leaf, k.name) for leaf, kinds in MALFORMED_KINDS.items() for k in kinds}
        # The sim's answer counts (its /diagnostics) agree with its ~/input_faults.
        for kind, key in DROPPED_ANSWERS.items():
            assert list(sim.answers.counts[kind]) == [injector.expected_counts(SIM).get(f"{b}/{key}", 0)
                                                      for b in cfg.boats], kind
        # The robots' commands were applied in the frame after the one they answer, before, during and after the
        # injection.
        for robot in robots:
            ledger = ledgers[robot]
            assert len(ledger.paired(first_injected)) >= rounds, robot
            assert ledger.mismatches(released + 50) == [], robot
    finally:
        executor.remove_node(injector)
        injector.destroy_node()


def test_dropped_answers_leave_the_boats_commands_in_their_frames(ros_context, inprocess_graph):
    cfg, graph = inprocess_graph
    executor = graph.executor
    sim, agent = graph.nodes["sim_node"], graph.nodes["agent_node"]
    rate_hz = sim.world.config.frame_rate_hz
    robots = [b for b in cfg.boats if b != cfg.teacher_boat]
    injector = Injector(cfg.boats, cfg.teacher_boat, context=ros_context)
    ledgers = {b: CommandLedger(injector, b, rate_hz) for b in robots}
    executor.add_node(injector)
    try:
        for b in robots:
            spin_until(executor, lambda b=b: injector.subscriber_count(f"/{b}/cmd_vel") >= 2, 20.0, "the sim")
        released = sail_after_release(executor, agent, ledgers)
        for _ in MALFORMED_KINDS["cmd_vel"]:  # each kind once per robot, 50 frames apart
            for boat in robots:
                step = agent.agent.step_count
                spin_until(executor, lambda s=step: agent.agent.step_count != s, 20.0, "the agent's next step")
                injector.send(f"/{boat}/cmd_vel", frame_stamp(sim.world.frame, rate_hz))
                frame = sim.world.frame
                spin_until(executor, lambda f=frame: sim.world.frame >= f + 50, 30.0, "50 frames")
        assert sim.faults.counts == injector.expected_counts(SIM)
        # non-finite, late, no frame, unreadable bytes: per robot
        assert len(injector.expected_counts(SIM)) == 4 * len(robots)
        late = {b: ledgers[b].mismatches(released + 50) for b in robots}
        assert late == {b: [] for b in robots}, f"commands not applied in the frame after theirs: {late}"
        assert all(len(ledgers[b].paired(released + 50)) >= 50 * len(MALFORMED_KINDS["cmd_vel"]) for b in robots)
    finally:
        executor.remove_node(injector)
        injector.destroy_node()


class GraphProbe:
    """What the test watches of a running graph: the sim clock's frame, the agent's phase, the boats' poses."""

    def __init__(self, node: Node, boats: list[str]):
        self.world = WorldListener(node, lambda _description: None)
        self.frame = -1
        self.phases: list[str] = []
        self.poses: dict[str, tuple[float, float] | None] = dict.fromkeys(boats)
        node.create_subscription(Clock, "/clock", self._on_clock, SENSOR)
        node.create_subscription(String, f"{AGENT}/phase", lambda m: self.phases.append(m.data), LATCHED)
        for b in boats:
            node.create_subscription(Odometry, f"/{b}/odom", lambda m, b=b: self._on_odom(b, m), SENSOR)

    def _on_clock(self, msg: Clock) -> None:
        if self.world.description is not None:
            rate_hz = self.world.description.frame_rate_hz
            self.frame = max(self.frame, frame_of(stamp_ns(msg.clock), rate_hz))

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
    # A lockstep_timeout short enough to see the sim go on without the agent in a few frames.
    cfg = GraphConfig(m=30, checkpoint_path=str(checkpoint), checkpoint_interval_steps=200, lockstep_timeout_s=3.0)
    specs = graph_specs(cfg)
    robots = [b for b in cfg.boats if b != cfg.teacher_boat]
    prefix_of = {s.package: colcon_install.install / s.package for s in specs}
    probe_node = Node("kill_probe", context=ros_context)
    executor.add_node(probe_node)
    probe = GraphProbe(probe_node, list(cfg.boats))
    faults = FaultWatch(probe_node, [SIM, AGENT])
    timeout_key = f"{robots[0]}/cmd_vel:no answer within lockstep_timeout"
    # The sim first (ProcessGraph starts the specs in order): every other node waits for its world description.
    graph = ProcessGraph(specs, tmp_path / "logs", env=colcon_install.env, prefix_of=prefix_of)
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
        # The first timed-out frame may miss one robot only (the agent killed between its two commands).
        assert re.search(r"lockstep: no answer from \['robot[12]'(, 'robot[12]')?\]", graph.log_text("sim_node"))
        assert all(probe.moved(poses_at_kill, b) > 0.0 for b in robots), "a robot stood still without its agent"
        assert checkpoint_step(checkpoint)[0] == saved_step  # SIGKILL wrote nothing

        # The same NodeSpec with resume: the agent loads its checkpoint and the lockstep runs again at full speed.
        restart = next(s for s in graph_specs(replace(cfg, resume=True)) if s.executable == "agent_node")
        graph.start(restart)
        faults.latest.pop(AGENT, None)  # the new agent's counts start from zero
        spin_until(executor, lambda: alive() and f"at step {saved_step}, resumed from {checkpoint}"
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
