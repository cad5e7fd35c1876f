"""autopilot_node: the world from its description, one stamped command per odom (zero until the wind is heard),
the core's decisions, faults; and with sim_node in lockstep, whole rounds counted on /teacher/event."""

from __future__ import annotations

import json
import math
import os
import sys

from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_common.clock import frame_stamp, stamp_ns
from sail_common.description import publish_world
from sail_common.messages import set_yaw
from sail_common.qos import COMMAND, LATCHED, LOCKSTEP
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from sail_common.world import WorldMismatch
from sail_sim.core import World, WorldConfig, default_course, describe
from sail_teleop.core import Autopilot
from sail_teleop.nodes.autopilot_node import AutopilotNode
from sensor_msgs.msg import LaserScan, PointCloud2
from std_msgs.msg import String

MAX_RATE = math.radians(40.0)
NS = f"/autopilot_test_{os.getpid()}"  # a namespace of this test run's own: no other graph can cross-talk


def odom_msg(k: int, x: float, y: float, yaw: float, u: float = 0.0, v: float = 0.0) -> Odometry:
    msg = Odometry()
    msg.header.stamp = frame_stamp(k, 40.0)
    msg.header.frame_id = "map"
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    set_yaw(msg.pose.pose.orientation, yaw)
    msg.twist.twist.linear.x, msg.twist.twist.linear.y = u, v
    return msg


def wind_msg(wind, k: int) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp = frame_stamp(k, 40.0)
    msg.header.frame_id = "map"
    msg.vector.x, msg.vector.y = float(wind[0]), float(wind[1])
    return msg


class Rig:
    """An autopilot node, and a probe that publishes the world, odom and wind and collects the commands."""

    def __init__(self, ros_context, executor, world_config=None, boats=("teacher",), overrides=()):
        self.executor = executor
        self.probe = Node("autopilot_probe", context=ros_context, namespace=NS)
        self.world_config = world_config or WorldConfig()
        self.world_publisher = publish_world(self.probe, describe(self.world_config, default_course(), boats))
        self.node = AutopilotNode(context=ros_context, namespace=NS,
                                  parameter_overrides=[Parameter("mode", value="lockstep"), *overrides])
        executor.add_node(self.node)
        executor.add_node(self.probe)
        self.odom = self.probe.create_publisher(Odometry, "teacher/odom", LOCKSTEP)
        self.wind = self.probe.create_publisher(Vector3Stamped, "wind", LOCKSTEP)
        self.commands = MessageCollector(self.probe, TwistStamped, "teacher/cmd_vel", COMMAND)

    def wait_configured(self) -> Rig:
        spin_until(self.executor, lambda: self.node.autopilot is not None, 10.0, "the world description")
        for pub in (self.odom, self.wind):
            wait_for_count(self.executor, pub.get_subscription_count, 1, what=f"{pub.topic_name} subscription")
        wait_for_count(self.executor, self.node.publisher.get_subscription_count, 1, what="cmd_vel subscription")
        return self

    def frame(self, k: int, x: float, y: float, yaw: float, u: float = 0.0, v: float = 0.0) -> None:
        """Frame k as the sim publishes it: the true wind and the boat's odom, both stamped k."""
        self.wind.publish(wind_msg(self.world_config.true_wind_map(), k))
        self.odom.publish(odom_msg(k, x, y, yaw, u, v))


@pytest.fixture
def rig(ros_context, executor):
    return Rig(ros_context, executor).wait_configured()


def test_a_frame_is_answered_once_its_odom_and_wind_both_came(rig, executor):
    # Heading 90 deg, far off the core's choice: it turns at once.
    rig.odom.publish(odom_msg(0, 0.0, 10.0, math.radians(90.0)))
    rig.wind.publish(wind_msg(rig.world_config.true_wind_map(), 1))  # another frame's wind pairs with nothing
    spin_until(executor, lambda: rig.node.pairing.open_stamps == [0, stamp_ns(frame_stamp(1, 40.0))], 10.0,
               "both messages")
    assert rig.commands.messages == []
    rig.wind.publish(wind_msg(rig.world_config.true_wind_map(), 0))
    (command,) = rig.commands.wait(executor, 1)
    assert stamp_ns(command.header.stamp) == 0 and abs(command.twist.angular.z) == pytest.approx(MAX_RATE)
    assert command.header.frame_id == "teacher/base_link" and rig.node.commands_sent == 1


def test_each_answer_is_stamped_with_its_frames_stamp_and_an_older_frame_is_late(rig, executor):
    frames = [0, 3, 7, 8, 60]  # within the frame window of each other
    for n, k in enumerate(frames):
        rig.frame(k, 0.0, 10.0, 0.0)
        rig.commands.wait(executor, n + 1)
    assert [stamp_ns(m.header.stamp) for m in rig.commands.messages] == \
        [stamp_ns(frame_stamp(k, 40.0)) for k in frames]
    rig.frame(5, 0.0, 10.0, 0.0)  # older than the newest frame answered: late, no answer
    spin_until(executor, lambda: rig.node.pairing.counts["late"] == 2, 10.0, "the late odom and wind")
    assert len(rig.commands.messages) == len(frames)


def test_the_node_makes_the_cores_decisions(rig, executor):
    """Frames of a real trajectory in, the same actions out as the core's act(obs, boat) in the trainer."""
    world = World(rig.world_config, default_course(), ("teacher",))
    reference = Autopilot(default_course(), rig.world_config)
    expected = []
    for k in range(120):
        obs = world.observe()
        action = reference.act(obs, 0)
        expected.append(reference.yaw_rates_radps[action])
        x, y, yaw = obs.pose[0]
        rig.frame(k, x, y, yaw, *obs.velocity_body[0])
        rig.commands.wait(executor, k + 1)
        world.step(np.array([rig.commands.messages[k].twist.angular.z]))
    assert [m.twist.angular.z for m in rig.commands.messages] == pytest.approx(expected, abs=1e-12)
    assert len(set(np.sign(expected))) > 1  # it did steer, not just hold


def test_the_world_description_sets_course_rules_and_turn_rate(ros_context, executor):
    world_config = WorldConfig(frame_rate_hz=20.0, contact_resets_to_start=True, true_wind_from_deg=45.0)
    rig = Rig(ros_context, executor, world_config=world_config).wait_configured()
    pilot = rig.node.autopilot
    assert pilot.world_config == world_config
    np.testing.assert_array_equal(pilot.boundary, default_course().boundary)
    rig.frame(0, 0.0, 10.0, math.radians(90.0))
    (command,) = rig.commands.wait(executor, 1)
    assert abs(command.twist.angular.z) == world_config.max_yaw_rate_radps == pytest.approx(math.radians(20.0))
    for name in ("course_file", "contact_resets_to_start", "frame_rate_hz", "max_turn_deg_per_frame"):
        assert not rig.node.has_parameter(name)  # the world's, not the node's


def test_a_boat_the_world_does_not_have_is_refused(ros_context, executor):
    Rig(ros_context, executor, boats=("robot1", "robot2"))
    with pytest.raises(WorldMismatch, match="autopilot_node drives 'teacher'"):
        spin_until(executor, lambda: False, 10.0, "the world description")


def test_bad_odom_is_counted_and_not_answered(rig, executor):
    faults = MessageCollector(rig.probe, String, f"{NS}/sail_autopilot/input_faults", LATCHED)
    rig.frame(1, math.nan, 0.0, 0.0)
    spin_until(executor, lambda: faults.messages and json.loads(faults.messages[-1].data), 10.0, "a fault count")
    assert json.loads(faults.messages[-1].data) == {"teacher/odom:non-finite position": 1}
    rig.frame(2, 0.0, 0.0, 0.0)  # the next good frame is answered, and only it
    (command,) = rig.commands.wait(executor, 1)
    assert rig.node.commands_sent == 1 and stamp_ns(command.header.stamp) == stamp_ns(frame_stamp(2, 40.0))


def test_a_non_unit_quaternion_and_a_far_future_odom_are_counted_and_not_answered(rig, executor):
    faults = MessageCollector(rig.probe, String, f"{NS}/sail_autopilot/input_faults", LATCHED)
    rig.frame(1, 0.0, 10.0, 0.0)
    rig.commands.wait(executor, 1)
    scaled = odom_msg(2, 0.0, 10.0, 0.3)
    scaled.pose.pose.orientation.w *= 2.0
    rig.odom.publish(scaled)
    rig.odom.publish(odom_msg(40 * 2**30, 0.0, 10.0, 0.0))
    expected = {"teacher/odom:orientation not a unit quaternion": 1,
                "teacher/odom:stamp far ahead of the current frame": 1}
    spin_until(executor, lambda: faults.messages and json.loads(faults.messages[-1].data) == expected, 10.0,
               f"fault counts {expected}")
    rig.frame(3, 0.0, 10.0, 0.0)
    rig.commands.wait(executor, 2)
    assert [stamp_ns(m.header.stamp) for m in rig.commands.messages] == [stamp_ns(frame_stamp(k, 40.0))
                                                                       for k in (1, 3)]


def test_bad_parameters_are_refused(ros_context):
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
    # Listeners of the boat's other per-frame outputs, where perception and the agent would be: the sim
    # starts lockstep once every per-frame output of the boat has one.
    heard = {"scan/target": 0, "scan/boundary": 0, "apparent_wind": 0, "reward": 0}
    for topic, msg_type in (("scan/target", LaserScan), ("scan/boundary", LaserScan),
                            ("apparent_wind", Vector3Stamped), ("reward", PointCloud2)):
        probe.create_subscription(msg_type, f"teacher/{topic}", lambda _m, t=topic: heard.__setitem__(t, heard[t] + 1),
                                  LOCKSTEP)

    def rounds() -> int:
        return sum(m.data == "round_complete" for m in events.messages)

    spin_until(executor, lambda: rounds() >= 5, 600.0, "5 round_complete events")
    names = [m.data.split(":")[0] for m in events.messages]
    assert names.count("target_reached") >= 10  # east, west, five times
    assert "boundary_contact" not in names and "stall" not in names, names
    assert min(heard.values()) > 0
