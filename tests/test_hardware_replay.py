"""Hardware in the loop without hardware: a sim round replayed as a noisy NMEA 0183 log through a real boat's graph.

The scripted teacher sails one whole round on the default course headless, and 2 s past it (sail_bringup.nmea_log:
World + Autopilot, as sail_bringup.exp_loop steps them). Its pose, velocity and apparent wind are written at 10 Hz as
the instruments of a real boat would send them: GNSS position with 1.5 m sigma, heading with
0.75 deg sigma, ground velocity with 0.1 m/s and apparent wind with 0.2 m/s sigma (seeded), a few
fixes dropped and a few wind sentences replaced by garbage. The log goes through nmea_node (file,
fast) -> odom_node + wind_node -> chart_ranger_node (with referee_node moving the target) ->
perception_node -> agent_node -> rudder_node, on the world world_node publishes. The states
perception publishes (what the agent reads) are compared with the sim's states at the same
instants, and each is discretised by the partition of a short headless paper run (m = 100).
The agent acts for the replayed boat alone, as a robot, greedily from that run's checkpoint
(learnt with three boats), and the rudder turns its commands into rudder angles.
"""

from dataclasses import fields
import math
from pathlib import Path
import subprocess
import sys

from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sail_agent.core import WORLD_FIELDS, SharedAgent
from sail_agent.nodes.agent_node import AgentNode
from sail_boat.core.rudder import RudderConfig
from sail_boat.nodes.nmea_node import NmeaNode
from sail_boat.nodes.odom_node import OdomNode
from sail_boat.nodes.rudder_node import RudderNode
from sail_boat.nodes.wind_node import WindNode
from sail_bringup.nmea_log import DATUM, EVERY, sail_round, write_log
from sail_common.clock import stamp_ns
from sail_common.qos import COMMAND, stream_qos
from sail_common.records import RecordLayout
from sail_common.testing import MessageCollector, spin_until
from sail_perception.core import NearnessFourier, PerceptionConfig
from sail_perception.nodes.chart_ranger_node import ChartRangerNode
from sail_perception.nodes.perception_node import PerceptionNode
from sail_sim.nodes.referee_node import RefereeNode
from sail_sim.nodes.world_node import WorldNode
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64

pytestmark = pytest.mark.slow

NS = "/teacher"
# At these noise levels the replayed state differs from the sim's by a median 5 % of its norm (p90 14 %): enough
# to cross a face of a 100-cell partition in about a third of the frames (measured 0.62 with these seeds); a
# replay broken anywhere (a wrong datum, frame, target or pairing) falls to chance, near 0.01-0.1.
FLOOR = 0.5


def headless_run(tmp_path) -> Path:
    """The checkpoint of a short headless paper run (m = 100, three boats): its partition is what the agent
    discretises with."""
    subprocess.run([sys.executable, "-m", "sail_bringup.experiment", "--m", "100", "--seed", "0", "--steps", "8000",
                    "--out", str(tmp_path / "exp"), "--progress", "none"], check=True, timeout=120)
    [checkpoint] = (tmp_path / "exp").glob("*/checkpoint.npz")
    return checkpoint


def agent_and_rudder(ros_context, checkpoint: Path):
    """agent_node for the replayed boat alone, a robot acting greedily from ``checkpoint`` (its settings), and
    rudder_node under it."""
    saved = SharedAgent.load(checkpoint).config
    settings = [Parameter(f.name, value=getattr(saved, f.name)) for f in fields(saved)
                if f.name != "evaluate" and f.name not in WORLD_FIELDS]
    agent = AgentNode(context=ros_context, parameter_overrides=[
        *settings, Parameter("boats", value=[NS[1:]]), Parameter("teacher_boats", value=[]),
        Parameter("mode", value="lockstep"), Parameter("evaluate", value=True), Parameter("resume", value=True),
        Parameter("checkpoint_path", value=str(checkpoint))])
    return agent, RudderNode(context=ros_context, namespace=NS)


def replay(ros_context, executor, log, n_lines, checkpoint):
    """The real boat's graph on ``log``; returns the odoms, states, commands, rudder angles and the nmea, world
    and agent nodes once every line is read and the agent has acted on the last state."""
    reliable, lockstep = Parameter("qos", value="reliable"), Parameter("mode", value="lockstep")
    nodes = [WorldNode(context=ros_context, parameter_overrides=[Parameter("boats", value=["teacher"])]),
             RefereeNode(context=ros_context, parameter_overrides=[lockstep]),
             ChartRangerNode(context=ros_context, namespace=NS, parameter_overrides=[lockstep]),
             PerceptionNode(context=ros_context, namespace=NS, parameter_overrides=[lockstep]),
             OdomNode(context=ros_context, namespace=NS, parameter_overrides=[
                 reliable, Parameter("datum_lat_deg", value=DATUM[0]), Parameter("datum_lon_deg", value=DATUM[1])]),
             WindNode(context=ros_context, namespace=NS, parameter_overrides=[reliable]),
             *agent_and_rudder(ros_context, checkpoint)]
    for node in nodes:
        executor.add_node(node)
    qos = stream_qos("lockstep")
    odoms = MessageCollector(nodes[0], Odometry, f"{NS}/odom", qos).messages
    winds = MessageCollector(nodes[0], Vector3Stamped, f"{NS}/apparent_wind", qos).messages
    states = MessageCollector(nodes[0], PointCloud2, f"{NS}/state", qos).messages
    commands = MessageCollector(nodes[0], TwistStamped, f"{NS}/cmd_vel", COMMAND).messages
    rudder = MessageCollector(nodes[0], Float64, f"{NS}/rudder/command", COMMAND).messages
    spin_until(executor, lambda: nodes[3].count_subscribers(f"{NS}/state") > 1 and nodes[6].agent is not None
               and nodes[2].count_publishers(f"{NS}/scan/target") > 0, 60.0, "the graph configured from the world")
    nmea = NmeaNode(context=ros_context, namespace=NS, parameter_overrides=[
        reliable, Parameter("source", value="file"), Parameter("file", value=str(log)),
        Parameter("replay", value="fast"), Parameter("replay_lines_per_poll", value=4),  # an epoch per poll
        Parameter("poll_rate_hz", value=500.0)])
    executor.add_node(nmea)
    spin_until(executor, lambda: nmea.source.lines_read >= n_lines and len(states) == len(odoms) == len(winds)
               and len(odoms) > 0, 100.0, "the whole log through the graph")
    spin_until(executor, lambda: commands and stamp_ns(commands[-1].header.stamp) == stamp_ns(states[-1].header.stamp),
               30.0, "the agent's command for the last state")
    return odoms, states, (commands, rudder), (nmea, nodes[0], nodes[6])


def test_a_noisy_replay_of_a_sim_round_gives_the_agent_the_sims_states(ros_context, executor, tmp_path):
    frames = sail_round()
    positions, garbage, n_lines = write_log(frames, tmp_path / "round.nmea")
    checkpoint = headless_run(tmp_path)
    partition = SharedAgent.load(checkpoint).discretiser
    odoms, states, (commands, rudder), (nmea, _, agent) = replay(ros_context, executor, tmp_path / "round.nmea",
                                                                 n_lines, checkpoint)
    fixes = np.array([p for p in positions if p is not None])
    layout = RecordLayout(NearnessFourier(PerceptionConfig()).layout)
    by_stamp = {stamp_ns(m.header.stamp): layout.values(m) for m in states}
    sim, seen, last_fault_epoch = [], [], max(j for j, p in enumerate(positions) if p is None)
    for msg in odoms:
        xy = (msg.pose.pose.position.x, msg.pose.pose.position.y)
        i = int(np.argmin(np.hypot(fixes[:, 1] - xy[0], fixes[:, 2] - xy[1])))  # the fix this odom was made from
        assert math.hypot(fixes[i, 1] - xy[0], fixes[i, 2] - xy[1]) < 0.01
        sim.append(frames[int(fixes[i, 0])][3])
        seen.append(by_stamp[stamp_ns(msg.header.stamp)])
    sim, seen = np.array(sim), np.array(seen, dtype=np.float64)
    same = partition.nearest(sim) == partition.nearest(seen)
    error = np.linalg.norm(seen - sim, axis=1) / np.linalg.norm(sim, axis=1)
    faults = nmea.faults.counts
    stepped = agent.agent.step_count - SharedAgent.load(checkpoint).step_count
    print(f"\nreplay: {len(frames)} frames, {len(positions)} epochs, {len(odoms)} states; same generator "
          f"{same.mean():.3f}; state error median {np.median(error):.3f} p90 {np.quantile(error, 0.9):.3f}; "
          f"nmea faults {faults}; agent steps {stepped}, commands {len(commands)}, rudder angles {len(rudder)}")
    # Every fix that was written became a state (the dropouts and garbage cost their own epochs only).
    assert len(odoms) >= len(fixes) - 1 and sum(faults.values()) >= garbage
    assert int(fixes[len(odoms) - 1, 0]) // EVERY > last_fault_epoch  # frames went on after the last fault
    assert same.mean() >= FLOOR
    # The agent stepped every replayed frame, past the faults, and commanded the boat at the replayed frames.
    assert stepped >= len(states) - 1
    assert {stamp_ns(c.header.stamp) for c in commands} <= set(by_stamp)
    after_faults = int(fixes[len(odoms) - 1, 0]) // EVERY > last_fault_epoch
    assert after_faults and stamp_ns(commands[-1].header.stamp) == stamp_ns(odoms[-1].header.stamp)
    assert len({c.twist.angular.z for c in commands}) > 1  # it turned, not only held a course
    # The rudder steered by the agent's commands (within its limit).
    angles = np.array([m.data for m in rudder])
    assert np.any(angles != 0.0) and np.all(np.abs(angles) <= RudderConfig().max_angle_rad)
