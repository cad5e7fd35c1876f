"""referee_node through a real rclpy executor: a world description, odometry, anchoring and true wind in, each boat's
reward records and events out; malformed input counted, missing input no obstacle."""

import json
import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_common.clock import frame_stamp, stamp_ns
from sail_common.description import publish_world
from sail_common.messages import set_yaw
from sail_common.qos import LATCHED, stream_qos
from sail_common.records import REWARD
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from sail_sim.core import WorldConfig, default_course, describe
from sail_sim.nodes.referee_node import RefereeNode
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Bool, String

BOATS = ("a", "b")
CFG = WorldConfig()
QOS = stream_qos("lockstep")


def stamp(k: int) -> Time:
    return frame_stamp(k, CFG.frame_rate_hz)


def odom(k: int, x: float, y: float, yaw: float = -1.0, u: float = 1.5, v: float = 0.0, frame_id="map") -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp(k)
    msg.header.frame_id = frame_id
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    set_yaw(msg.pose.pose.orientation, yaw)
    msg.twist.twist.linear.x, msg.twist.twist.linear.y = u, v
    return msg


class Rig:
    """The referee, and a driver publishing the world and its inputs and collecting what it publishes."""

    def __init__(self, context, executor):
        self.executor = executor
        self.driver = Node("driver", context=context)
        executor.add_node(self.driver)
        self.world_publisher = publish_world(self.driver, describe(CFG, default_course(), BOATS))
        self.node = RefereeNode(context=context, parameter_overrides=[Parameter("mode", value="lockstep")])
        executor.add_node(self.node)
        self.odom = {b: self.driver.create_publisher(Odometry, f"/{b}/odom", QOS) for b in BOATS}
        self.anchored = {b: self.driver.create_publisher(Bool, f"/{b}/anchored", LATCHED) for b in BOATS}
        self.wind = self.driver.create_publisher(Vector3Stamped, "/wind", QOS)
        self.rewards = {b: MessageCollector(self.driver, PointCloud2, f"/{b}/reward", QOS) for b in BOATS}
        self.events = {b: MessageCollector(self.driver, String, f"/{b}/event", QOS) for b in BOATS}
        self.faults = MessageCollector(self.driver, String, "/sail_referee/input_faults", LATCHED)
        spin_until(executor, lambda: self.node.referee is not None, 10.0, "the world description")
        for pub in [*self.odom.values(), *self.anchored.values(), self.wind]:
            wait_for_count(executor, pub.get_subscription_count, 1, what=f"the referee on {pub.topic_name}")

    def reward_values(self, boat: str, n: int) -> list[tuple[int, float]]:
        msgs = self.rewards[boat].wait(self.executor, n)
        assert all(REWARD.fault(m) is None for m in msgs)
        return [(stamp_ns(m.header.stamp), float(REWARD.values(m)[0])) for m in msgs]

    def wait_faults(self, expected: dict) -> None:
        def matches():
            return bool(self.faults.messages) and json.loads(self.faults.messages[-1].data) == expected

        spin_until(self.executor, matches, 10.0, f"fault counts {expected}")


@pytest.fixture
def rig(ros_context, executor):
    return Rig(ros_context, executor)


def test_nothing_per_frame_exists_before_the_world_description(ros_context, executor):
    node = RefereeNode(context=ros_context)
    executor.add_node(node)
    executor.spin_once(timeout_sec=0.1)
    assert node.referee is None
    assert not [t for t, _ in node.get_topic_names_and_types() if t.endswith(("/odom", "/reward"))]


def test_each_boat_is_judged_from_its_own_poses_the_first_frame_as_frame_0(rig):
    rig.odom["a"].publish(odom(0, 0.0, 0.0))
    rig.odom["a"].publish(odom(1, 0.05, 0.0))
    rig.odom["b"].publish(odom(0, -10.0, 0.0))
    assert rig.reward_values("a", 2) == [(stamp_ns(stamp(0)), 0.0), (stamp_ns(stamp(1)), CFG.reward_step)]
    assert rig.reward_values("b", 1) == [(stamp_ns(stamp(0)), 0.0)]
    # Into the east target (x from 60 to 80, y +-15): entered, with its name; the reward after the event.
    rig.odom["a"].publish(odom(2, 59.99, 0.0, yaw=0.0))
    rig.odom["a"].publish(odom(3, 60.01, 0.0, yaw=0.0))
    assert rig.reward_values("a", 4)[3] == (stamp_ns(stamp(3)), CFG.reward_target)
    assert [m.data for m in rig.events["a"].wait(rig.executor, 1)] == ["target_reached:east"]
    assert rig.node.referee.target_index.tolist() == [1, 0] and rig.node.faults.total == 0


def test_an_anchored_boat_is_held_and_stopped_dead_at_the_boundary_is_a_contact(rig):
    rig.odom["a"].publish(odom(0, 0.0, -39.9, u=1.0))
    rig.anchored["a"].publish(Bool(data=True))
    spin_until(rig.executor, lambda: rig.node.anchored[0], 10.0, "the anchoring report")
    rig.odom["a"].publish(odom(1, 0.0, -39.9, u=0.0))
    assert rig.reward_values("a", 2)[1][1] == 0.0
    rig.anchored["a"].publish(Bool(data=False))
    spin_until(rig.executor, lambda: not rig.node.anchored[0], 10.0, "the release")
    # Put back within the contact margin (0.05 m) of the south boundary with zero velocity: the sim's contact.
    rig.odom["a"].publish(odom(2, 0.0, -39.96, u=0.0))
    assert rig.reward_values("a", 3)[2][1] == CFG.reward_boundary
    assert [m.data for m in rig.events["a"].wait(rig.executor, 1)] == ["boundary_contact"]


def true_wind(k: int, x: float, y: float) -> Vector3Stamped:
    msg = Vector3Stamped(header=odom(k, 0.0, 0.0).header)
    msg.vector.x, msg.vector.y = x, y
    return msg


@pytest.mark.parametrize("frame_0_wind, reward", [((10.0, 0.0), CFG.reward_step), (None, CFG.reward_stall)])
def test_the_frame_is_judged_in_the_true_wind_of_the_frame_it_started_from(rig, frame_0_wind, reward):
    # Heading east at 0.5 m/s: below stall speed, in the dead zone of the default wind (from 22.5 deg).
    default = tuple(CFG.true_wind_map())
    if frame_0_wind is not None:  # blowing from the west, the way the boat heads to: no stall
        rig.wind.publish(true_wind(0, *frame_0_wind))
    rig.wind.publish(true_wind(1, *default))
    spin_until(rig.executor, lambda: rig.node.winds.at(stamp_ns(stamp(1))) == default, 10.0, "the winds")
    rig.odom["a"].publish(odom(0, 0.0, 0.0, yaw=0.0, u=0.5))
    rig.odom["a"].publish(odom(1, 0.0125, 0.0, yaw=0.0, u=0.5))
    assert rig.reward_values("a", 2)[1][1] == reward


def test_malformed_input_is_counted_and_dropped_and_the_boat_judged_on(rig):
    bad_quaternion = odom(1, 1.0, 0.0)
    bad_quaternion.pose.pose.orientation.w = 2.0
    nan_wind = true_wind(0, math.nan, 0.0)
    rig.odom["a"].publish(odom(0, 0.0, 0.0))
    for msg in (odom(1, math.nan, 0.0), bad_quaternion, odom(1, 1.0, 0.0, frame_id="odom"),
                odom(1, 0.01, 0.0, u=math.inf), odom(0, 0.0, 0.0)):
        rig.odom["a"].publish(msg)
    rig.wind.publish(nan_wind)
    rig.odom["a"].publish(odom(1, 0.01, 0.0))
    rig.odom["a"].publish(odom(1, 0.02, 0.0))
    rig.odom["a"].publish(odom(0, 0.02, 0.0))
    rig.wait_faults({"a/odom:non-finite position": 1, "a/odom:orientation not a unit quaternion": 1,
                     "a/odom:header.frame_id is not map": 1, "a/odom:non-finite velocity": 1,
                     "a/odom:duplicate stamp": 2, "a/odom:late stamp": 1, "/wind:non-finite true wind": 1})
    assert [r for _, r in rig.reward_values("a", 2)] == [0.0, CFG.reward_step]
    rig.odom["a"].publish(odom(2, 0.03, 0.0))
    assert rig.reward_values("a", 3)[2] == (stamp_ns(stamp(2)), CFG.reward_step)


def test_a_world_published_again_starts_every_boat_anew(rig):
    rig.odom["a"].publish(odom(0, 0.0, 0.0))
    rig.odom["a"].publish(odom(1, 0.05, 0.0))
    rig.reward_values("a", 2)
    rig.world_publisher.publish(String(data=describe(CFG, default_course(), BOATS).to_json()))
    spin_until(rig.executor, lambda: rig.node.world.restarts == 1, 10.0, "the world again")
    rig.odom["a"].publish(odom(0, 0.0, 0.0))
    assert rig.reward_values("a", 3)[2] == (0, 0.0)
    assert np.array_equal(rig.node.referee.target_index, [0, 0]) and rig.node.faults.total == 0
