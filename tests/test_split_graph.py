"""The graph without the sim's sensors follows the standard graph frame for frame, in lockstep.

``split.launch.xml`` (sim_node with ``publish_scans`` and ``publish_referee`` false, a
chart_ranger_node per boat, referee_node) against ``lockstep.launch.xml``, same seed and
configuration, each in one process on one executor: for 5,000 frames every boat's state after each
step (pose, body velocity, applied yaw rate), every frame's state vectors as the agent received
them, rewards, applied teacher actions, chosen actions and phase, and every event, are equal to the
bit; so are the partition's generators and the Q-table at the end, and the referee's targets and
rounds are the sim's own.
"""

from dataclasses import replace

import numpy as np
import pytest
from sail_agent.core import preset_values
from sail_bringup.graph import InProcessGraph
from sail_bringup.launch_file import package_share
from sail_bringup.scenario import GraphConfig, graph_specs
from sail_common.qos import LOCKSTEP
from sail_common.testing import spin_until
from std_msgs.msg import String

from tests.test_equivalence import StepLog

FRAMES = 5_000
M = 20
SEED = 7
BOATS = GraphConfig().boats


class TrackLog:
    """Wraps World.step of the sim's world to keep each boat's state after every step."""

    def __init__(self, world, frames: int):
        self.frames = frames
        self.rows = []
        self._world = world
        self._step = world.step
        world.step = self

    def __call__(self, yaw_rates):
        result = self._step(yaw_rates)
        if len(self.rows) < self.frames:
            obs = self._world.observe()
            self.rows.append(np.column_stack([obs.pose, obs.velocity_body, obs.applied_yaw_rate_radps]))
        return result


def run_graph(context, sim_sensors: bool) -> dict:
    """FRAMES frames of the lockstep graph with the sim's sensors or without; what each kept."""
    # Timeouts above any process stall: a frame stepped without a boat would change the trajectory.
    cfg = replace(GraphConfig(), m=M, seed=SEED, lockstep_timeout_s=10.0, sim_sensors=sim_sensors,
                  agent_parameters=(("missing_boat_timeout_s", 10.0), *preset_values("paper").items()))
    graph = InProcessGraph(graph_specs(cfg), context)
    try:
        events = {b: [] for b in BOATS}
        probe = graph.nodes["sim_node"]  # the events are heard on the graph's own executor, before frame 0
        for b in BOATS:
            probe.create_subscription(String, f"/{b}/event", lambda m, b=b: events[b].append(m.data), LOCKSTEP)
        track = TrackLog(graph.nodes["sim_node"].world, FRAMES)
        node = graph.nodes["agent_node"]
        spin_until(graph.executor, lambda: node.agent is not None, 30.0, "the agent's world")
        log = StepLog(node.agent, FRAMES)
        spin_until(graph.executor, lambda: len(log.rows) >= FRAMES and len(track.rows) >= FRAMES, 300.0,
                   f"{FRAMES} frames of the graph")
        referee = graph.nodes.get("referee_node")
        world = graph.nodes["sim_node"].world
        return {"log": log, "agent": node.agent, "track": np.array(track.rows), "events": events,
                "sim_targets": (world.target_index, world.rounds_completed),
                "referee_targets": None if referee is None else (referee.referee.target_index,
                                                                 referee.referee.rounds_completed)}
    finally:
        graph.destroy()


def _without_switches(spec):
    return replace(spec, parameters={k: v for k, v in spec.parameters.items() if not k.startswith("publish_")})


def test_the_split_launch_file_is_the_standard_graph_with_the_sensors_moved_off_the_sim():
    specs = graph_specs(GraphConfig(sim_sensors=False, m=30))
    assert (package_share("sail_bringup") / "launch" / "split.launch.xml").is_file()
    assert specs[0].executable == "sim_node"
    assert (specs[0].parameters["publish_scans"], specs[0].parameters["publish_referee"]) == (False, False)
    assert [(s.executable, s.namespace, s.parameters) for s in specs[1:5]] == [
        ("referee_node", "", {"mode": "lockstep"}), ("chart_ranger_node", "/teacher", {"mode": "lockstep"}),
        ("chart_ranger_node", "/robot1", {"mode": "lockstep"}), ("chart_ranger_node", "/robot2", {"mode": "lockstep"})]
    standard = graph_specs(GraphConfig(m=30))
    assert (standard[0].parameters["publish_scans"], standard[0].parameters["publish_referee"]) == (True, True)
    assert [_without_switches(s) for s in specs if s.executable not in ("referee_node", "chart_ranger_node")] == \
        [_without_switches(s) for s in standard]


@pytest.mark.slow
def test_the_split_graph_and_the_standard_graph_agree_frame_for_frame(ros_context):
    standard = run_graph(ros_context, sim_sensors=True)
    split = run_graph(ros_context, sim_sensors=False)
    rows = standard["log"].rows
    phases = [row[4].value for row in rows]
    assert phases[0] == "record" and "teach" in phases, "the run must reach teaching"
    np.testing.assert_array_equal(split["track"], standard["track"])
    for k, (s, g) in enumerate(zip(split["log"].rows, rows, strict=True)):
        for name, a, b in zip(("states", "rewards", "applied", "actions", "phase"), s, g, strict=True):
            same = a == b if name == "phase" else np.array_equal(a, b)
            assert same, f"frame {k}: {name} differ:\nsplit    {a}\nstandard {b}"
    rewards = np.array([row[1] for row in rows])
    assert (rewards >= 1000.0).any() and (rewards <= -10000.0).any(), "targets and contacts must be judged"
    # Every event of the frames both ran (the slower graph may have published a few frames more).
    for b in BOATS:
        n = min(len(split["events"][b]), len(standard["events"][b]))
        assert n > 0 and split["events"][b][:n] == standard["events"][b][:n], b
    for got, want in zip(split["referee_targets"], split["sim_targets"], strict=True):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(split["agent"].discretiser.generators, standard["agent"].discretiser.generators)
    assert np.count_nonzero(standard["log"].q_at_end) > 0
    np.testing.assert_array_equal(split["log"].q_at_end, standard["log"].q_at_end)
