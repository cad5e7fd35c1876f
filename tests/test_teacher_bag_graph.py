"""The lockstep graph recorded by bag_recorder_node, read back with rosbags, and learnt from.

- Every message of a short session is in the bag as a probe subscriber received it: its topic, type,
  content (the bag's CDR bytes deserialised by rclpy equal the message the probe got; the bytes are the
  publisher's own, whose padding a re-serialisation need not repeat) and stamp, for every frame up to one
  well before the graph was stopped (the last frames' messages may still be queued when it stops).
- A session of the scripted teacher under the paper learner's schedule (its first round recorded, one
  teaching round, 800 anchored frames, teaching again) is recorded; ``sail-experiment --teacher-bag``
  then trains from the bag's teacher with simulated robots and ends with the graph agent's Q-table and
  partition, to the bit, and with the live headless trainer's (same seed, same frames, wire-exact).
"""

from __future__ import annotations

from dataclasses import replace
import json

import numpy as np
import pytest
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader
from sail_agent.core import SharedAgent
from sail_bringup.exp_files import CHECKPOINT_NAME, SUMMARY_NAME
from sail_bringup.experiment import main
from sail_bringup.graph import InProcessGraph, parameter_list
from sail_bringup.nodes.bag_recorder_node import BagRecorderNode, message_class, reader_qos
from sail_bringup.scenario import GraphConfig, graph_specs
from sail_common.clock import NS_PER_S, stamp_ns
from sail_common.testing import spin_until

M, SEED, TEACH_ROUNDS, ANCHOR_STEPS = 20, 7, 1, 800
FRAMES = 6_000


def graph_config() -> GraphConfig:
    # Timeouts above any process stall: a frame stepped without a boat would change the trajectory.
    return replace(GraphConfig(), m=M, seed=SEED, teach_rounds=TEACH_ROUNDS, anchor_steps=ANCHOR_STEPS,
                   lockstep_timeout_s=10.0, agent_parameters=(("missing_boat_timeout_s", 10.0),))


class Probe(Node):
    """Subscribes to every topic the recorder records, keeping each message and its time as the recorder
    stamps it (its header stamp, else the newest /clock heard)."""

    def __init__(self, recorder: BagRecorderNode, **kwargs):
        super().__init__("bag_probe", **kwargs)
        self.clock_ns = 0
        self.messages: dict[str, list[tuple[int, object]]] = {t.name: [] for t in recorder.topics}
        for topic in recorder.topics:
            self.create_subscription(message_class(topic.msgtype), topic.name,
                                     lambda msg, t=topic: self._on(t, msg), reader_qos(topic.qos, "lockstep"))

    def _on(self, topic, msg) -> None:
        if topic.name == "/clock":
            self.clock_ns = stamp_ns(msg.clock)
        stamp = (stamp_ns(msg.clock) if topic.name == "/clock" else stamp_ns(msg.header.stamp)) if topic.stamped \
            else self.clock_ns
        self.messages[topic.name].append((stamp, msg))


def record(context, path, frames: int, probe: bool = False):
    """Run the lockstep graph with a recorder (and a probe) made before it until the agent has stepped
    ``frames`` + 3 frames; the agent's Q-table and phases at ``frames`` frames, and the probe."""
    executor = EventsExecutor(context=context)
    cfg = graph_config()
    recorder = BagRecorderNode(context=context, parameter_overrides=parameter_list(
        {"path": str(path), "boats": list(cfg.boats), "mode": cfg.mode}))
    executor.add_node(recorder)
    listener = Probe(recorder, context=context) if probe else None
    if listener is not None:
        executor.add_node(listener)
    graph = InProcessGraph(graph_specs(cfg), context, executor)
    at_frames = {}
    try:
        node = graph.nodes["agent_node"]
        spin_until(executor, lambda: node.agent is not None, 30.0, "the agent's world")
        agent = node.agent
        step = agent.step

        def step_and_keep(*args, **kwargs):
            decision = step(*args, **kwargs)
            if agent.step_count == frames:
                partition = agent.discretiser
                at_frames.update(q=agent.q.copy(), phases=[(h.step, h.phase.value) for h in agent.schedule.history],
                                 generators=None if partition is None else partition.generators.copy())
            return decision

        agent.step = step_and_keep
        # The executor takes events in order: once the agent stepped frame frames + 2, the recorder has
        # taken every message of frames up to frames + 1.
        spin_until(executor, lambda: agent.step_count >= frames + 3, 300.0, f"{frames} frames of the graph")
    finally:
        graph.destroy()
        recorder.close()
    return at_frames, listener


def type_name(msg) -> str:
    """The ROS 2 type name of an rclpy message (``nav_msgs/msg/Odometry``)."""
    return f"{type(msg).__module__.split('.')[0]}/msg/{type(msg).__name__}"


def bag_messages(path) -> tuple[dict, dict]:
    """Per topic the (timestamp, bytes) of every message, and each topic's type."""
    messages, types = {}, {}
    with Reader(path) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for connection, timestamp, data in reader.messages():
            messages.setdefault(connection.topic, []).append((timestamp, bytes(data)))
    return messages, types


def test_every_message_of_the_session_is_in_the_bag_as_it_was_published(ros_context, tmp_path):
    frames = 200
    _, probe = record(ros_context, tmp_path / "bag", frames, probe=True)
    bag, types = bag_messages(tmp_path / "bag")
    cutoff = (frames - 2) * NS_PER_S // 40  # a frame every subscriber had taken before the graph stopped
    for name, received in probe.messages.items():
        assert not received or types[name] == type_name(received[0][1]), name
        cls = message_class(types[name])
        heard = [(stamp, msg) for stamp, msg in received if stamp <= cutoff]
        kept = [(stamp, deserialize_message(data, cls)) for stamp, data in bag.get(name, []) if stamp <= cutoff]
        assert kept == heard, name
    per_frame = ("/clock", "/wind", "/teacher/odom", "/teacher/state", "/robot2/reward", "/robot1/scan/boundary",
                 "/robot1/cmd_vel", "/teacher/cmd_vel")
    for name in per_frame:  # every frame from 0 on, none lost
        stamps = [stamp for stamp, _ in bag[name] if stamp <= cutoff]
        assert stamps == [k * NS_PER_S // 40 for k in range(frames - 1)], name
    for name in ("/world_description", "/sail_agent/phase", "/teacher/anchored"):
        assert bag[name], name


@pytest.mark.slow
def test_a_recorded_session_teaches_the_graphs_q_table(ros_context, tmp_path):
    at_frames, _ = record(ros_context, tmp_path / "session", FRAMES)
    phases = [phase for _, phase in at_frames["phases"]]
    assert phases[:3] == ["teach", "anchor", "teach"], phases
    common = ["--m", str(M), "--seed", str(SEED), "--steps", str(FRAMES), "--teach-rounds", str(TEACH_ROUNDS),
              "--anchor-steps", str(ANCHOR_STEPS), "--wire-exact", "--track-last-steps", "0", "--progress", "none"]
    assert main([*common, "--teacher-bag", str(tmp_path / "session"), "--out", str(tmp_path / "bag")]) == 0
    assert main([*common, "--out", str(tmp_path / "live")]) == 0
    run = f"random_m{M:03d}_seed{SEED}"
    from_bag = SharedAgent.load(tmp_path / "bag" / run / CHECKPOINT_NAME)
    live = SharedAgent.load(tmp_path / "live" / run / CHECKPOINT_NAME)
    assert np.count_nonzero(at_frames["q"]) > 0
    np.testing.assert_array_equal(from_bag.q, at_frames["q"])
    np.testing.assert_array_equal(from_bag.discretiser.generators, at_frames["generators"])
    np.testing.assert_array_equal(live.q, at_frames["q"])
    summary = json.loads((tmp_path / "bag" / run / SUMMARY_NAME).read_text())
    assert [(p["step"], p["to"]) for p in summary["phases"] if p["to"] != "done"] == \
        [tuple(p) for p in at_frames["phases"]]
    assert summary["teacher_bag"]["world_differences"] == []
