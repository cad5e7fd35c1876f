"""autopilot_node: one command per odom (zero until the wind is heard), the core's decisions, faults;
and with sim_node in lockstep, whole rounds counted on /teacher/event."""

from __future__ import annotations

import json
import math
import os
import sys

from geometry_msgs.msg import Twist, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_common.qos import COMMAND, LATCHED, LOCKSTEP
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from sail_sim.core import World, WorldConfig, default_course
from sail_teleop.core import Autopilot
from sail_teleop.nodes.autopilot_node import AutopilotNode
from std_msgs.msg import String

MAX_RATE = math.radians(40.0)
NS = f"/autopilot_test_{os.getpid()}"  # a namespace of this test run's own: no other graph can cross-talk


def odom_msg(x: float, y: float, yaw: float, u: float = 0.0, v: float = 0.0) -> Odometry:
    msg = Odometry()
    msg.header.frame_id = "map"
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    msg.twist.twist.linear.x, msg.twist.twist.linear.y = u, v
    return msg


def wind_msg(wind) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.frame_id = "map"
    msg.vector.x, msg.vector.y = float(wind[0]), float(wind[1])
    return msg


@pytest.fixture
def rig(ros_context, executor):
    node = AutopilotNode(context=ros_context, parameter_overrides=[Parameter("mode", value="lockstep")],
                         namespace=NS)
    probe = Node("autopilot_probe", context=ros_context, namespace=NS)
    executor.add_node(node)
    executor.add_node(probe)
    odom = probe.create_publisher(Odometry, "teacher/odom", LOCKSTEP)
    wind = probe.create_publisher(Vector3Stamped, "wind", LOCKSTEP)
    commands = MessageCollector(probe, Twist, "teacher/cmd_vel", COMMAND)
    for pub in (odom, wind):
        wait_for_count(executor, pub.get_subscription_count, 1, what=f"{pub.topic_name} subscription")
    wait_for_count(executor, lambda: node.publisher.get_subscription_count(), 1, what="cmd_vel subscription")
    return node, probe, odom, wind, commands


def test_one_command_per_odom_zero_until_the_wind_is_heard(rig, executor):
    node, _, odom, wind, commands = rig
    # Heading 90 deg, far off the core's choice: with wind it would turn at once.
    for k in range(3):
        odom.publish(odom_msg(0.0, 10.0, math.radians(90.0)))
        commands.wait(executor, k + 1)
    assert [m.angular.z for m in commands.messages] == [0.0, 0.0, 0.0]
    wind.publish(wind_msg(WorldConfig().true_wind_map()))
    spin_until(executor, lambda: node.true_wind_map is not None, 10.0, "the wind")
    odom.publish(odom_msg(0.0, 10.0, math.radians(90.0)))
    commands.wait(executor, 4)
    assert abs(commands.messages[3].angular.z) == pytest.approx(MAX_RATE)
    assert node.commands_sent == 4


def test_the_node_makes_the_cores_decisions(rig, executor):
    """Odoms of a real trajectory in, the same actions out as the core's act(obs, boat) in the trainer."""
    node, _, odom, wind, commands = rig
    world_config = WorldConfig()
    wind.publish(wind_msg(world_config.true_wind_map()))
    spin_until(executor, lambda: node.true_wind_map is not None, 10.0, "the wind")
    world = World(world_config, default_course(), ("teacher",))
    reference = Autopilot(default_course(), world_config)
    expected = []
    for k in range(120):
        obs = world.observe()
        action = reference.act(obs, 0)
        expected.append(reference.yaw_rates_radps[action])
        x, y, yaw = obs.pose[0]
        odom.publish(odom_msg(x, y, yaw, *obs.velocity_body[0]))
        commands.wait(executor, k + 1)
        world.step(np.array([commands.messages[k].angular.z]))
    assert [m.angular.z for m in commands.messages] == pytest.approx(expected, abs=1e-12)
    assert len(set(np.sign(expected))) > 1  # it did steer, not just hold


def test_bad_odom_is_counted_and_not_answered(rig, executor):
    """An extra answer would be taken for the next frame's by a lockstep sim: a bad odom gets none."""
    node, probe, odom, wind, commands = rig
    faults = MessageCollector(probe, String, f"{NS}/sail_autopilot/input_faults", LATCHED)
    wind.publish(wind_msg(WorldConfig().true_wind_map()))
    spin_until(executor, lambda: node.true_wind_map is not None, 10.0, "the wind")
    odom.publish(odom_msg(math.nan, 0.0, 0.0))
    spin_until(executor, lambda: faults.messages and json.loads(faults.messages[-1].data), 10.0, "a fault count")
    assert json.loads(faults.messages[-1].data) == {"teacher/odom:non-finite pose or velocity": 1}
    odom.publish(odom_msg(0.0, 0.0, 0.0))  # the next good odom is answered, and only it
    commands.wait(executor, 1)
    assert node.commands_sent == 1


def test_bad_parameters_are_refused(ros_context, tmp_path):
    with pytest.raises(InvalidParameterValueException, match="cannot read"):
        AutopilotNode(context=ros_context, parameter_overrides=[Parameter("course_file", value=str(tmp_path / "x"))])
    with pytest.raises(InvalidParameterValueException, match="sweep_step_deg"):
        AutopilotNode(context=ros_context, parameter_overrides=[Parameter("sweep_step_deg", value=0.0)])


def test_five_rounds_with_sim_node_in_lockstep(ros_context, executor, launch):
    """sim_node and autopilot_node as processes in lockstep; the rounds counted on /teacher/event."""
    python = sys.executable
    launch.start([python, "-m", "sail_sim.nodes.sim_node", "--ros-args", "-r", f"__ns:={NS}", "-p", "boats:=[teacher]",
                  "-p", "mode:=lockstep", "-p", "lockstep_timeout:=5.0"], name="sim_node")
    launch.start([python, "-m", "sail_teleop.nodes.autopilot_node", "--ros-args", "-r", f"__ns:={NS}",
                  "-p", "mode:=lockstep"],
                 name="autopilot_node")
    probe = Node("rounds_probe", context=ros_context, namespace=NS)
    executor.add_node(probe)
    events = MessageCollector(probe, String, "teacher/event", LOCKSTEP)

    def rounds() -> int:
        return sum(m.data == "round_complete" for m in events.messages)

    spin_until(executor, lambda: rounds() >= 5, 600.0, "5 round_complete events")
    names = [m.data.split(":")[0] for m in events.messages]
    assert names.count("target_reached") >= 10  # east, west, five times
    assert "boundary_contact" not in names and "stall" not in names, names
