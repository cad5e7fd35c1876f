"""chart_ranger_node through a real rclpy executor: a world description, one boat's odometry and the referee's rewards
in, its two scans out, paired by stamp; malformed input counted, missing input no obstacle."""

from __future__ import annotations

import json
import math

from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_common.clock import frame_stamp
from sail_common.description import publish_world
from sail_common.messages import set_yaw
from sail_common.qos import LATCHED, stream_qos
from sail_common.records import REWARD, RecordLayout
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from sail_perception.nodes.chart_ranger_node import ChartRangerNode
from sail_sim.core import Chart, WorldConfig, default_course, describe
from sail_sim.nodes.frame_outputs import RANGE_MAX_M
from sensor_msgs.msg import LaserScan, PointCloud2
from std_msgs.msg import String

NS = "robot1"
BOATS = ("teacher", "robot1", "robot2")
CFG = WorldConfig()
QOS = stream_qos("lockstep")
CHART = Chart(default_course(), CFG.n_rays)


def stamp(k: int) -> Time:
    return frame_stamp(k, CFG.frame_rate_hz)


def odom(k: int, x: float, y: float, yaw: float, frame_id="map") -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp(k)
    msg.header.frame_id = frame_id
    msg.child_frame_id = f"{NS}/base_link"
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    set_yaw(msg.pose.pose.orientation, yaw)
    msg.twist.twist.linear.x = 1.0
    return msg


def reward(k: int, value: float) -> PointCloud2:
    return REWARD.message(np.array([value]), stamp(k))


class Rig:
    """The ranger of boat robot1, and a driver publishing the world and its inputs and collecting its scans."""

    def __init__(self, context, executor, overrides=()):
        self.executor = executor
        self.driver = Node("driver", context=context)
        executor.add_node(self.driver)
        self.world_publisher = publish_world(self.driver, describe(CFG, default_course(), BOATS))
        self.node = ChartRangerNode(context=context, namespace=NS,
                                    parameter_overrides=[Parameter("mode", value="lockstep"), *overrides])
        executor.add_node(self.node)
        self.odom = self.driver.create_publisher(Odometry, f"/{NS}/odom", QOS)
        self.reward = self.driver.create_publisher(PointCloud2, f"/{NS}/reward", QOS)
        self.scans = {leaf: MessageCollector(self.driver, LaserScan, f"/{NS}/scan/{leaf}", QOS)
                      for leaf in ("target", "boundary")}
        self.faults = MessageCollector(self.driver, String, f"/{NS}/sail_chart_ranger/input_faults", LATCHED)
        spin_until(executor, lambda: self.node.pairing is not None, 10.0, "the world description")
        for pub in (self.odom, self.reward):
            wait_for_count(executor, pub.get_subscription_count, 1, what=f"the ranger on {pub.topic_name}")
        for collector in self.scans.values():
            wait_for_count(executor, lambda c=collector: c.subscription.get_publisher_count(), 1)

    def frame(self, k: int, pose: tuple, value: float, reward_first=False) -> None:
        msgs = [(self.odom, odom(k, *pose)), (self.reward, reward(k, value))]
        for pub, msg in reversed(msgs) if reward_first else msgs:
            pub.publish(msg)

    def wait_scans(self, n: int) -> list[tuple[LaserScan, LaserScan]]:
        return list(zip(self.scans["target"].wait(self.executor, n), self.scans["boundary"].wait(self.executor, n),
                        strict=True))

    def wait_faults(self, expected: dict) -> None:
        def matches():
            return bool(self.faults.messages) and json.loads(self.faults.messages[-1].data) == expected

        spin_until(self.executor, matches, 10.0, f"fault counts {expected}")


@pytest.fixture
def rig(ros_context, executor):
    return Rig(ros_context, executor)


def assert_scans(scans: tuple[LaserScan, LaserScan], k: int, pose: tuple, target_index: int) -> None:
    want = CHART.ranges(*pose, target_index).astype(np.float32)
    for msg, ranges in zip(scans, want, strict=True):
        assert msg.header.stamp == stamp(k) and msg.header.frame_id == f"{NS}/base_link"
        assert (msg.angle_min, msg.angle_increment) == (0.0, np.float32(math.radians(1.0)))
        assert (msg.range_min, msg.range_max) == (0.0, RANGE_MAX_M)
        assert np.array_equal(np.frombuffer(msg.ranges, dtype=np.float32), ranges)


def test_nothing_per_frame_exists_before_the_world_description(ros_context, executor):
    node = ChartRangerNode(context=ros_context, namespace=NS)
    executor.add_node(node)
    executor.spin_once(timeout_sec=0.1)
    assert node.pairing is None and not hasattr(node, "outputs")


def test_a_frame_gives_the_sims_scans_with_its_stamp_in_either_order_and_a_target_entry_moves_on(rig):
    rig.frame(0, (0.0, 10.0, -1.2), 0.0)
    rig.frame(1, (0.05, 10.0, -1.2), -1.0, reward_first=True)
    scans = rig.wait_scans(2)
    assert_scans(scans[0], 0, (0.0, 10.0, -1.2), 0)
    assert_scans(scans[1], 1, (0.05, 10.0, -1.2), 0)
    rig.frame(2, (60.5, 0.0, 0.0), CFG.reward_target)  # entered the east target: the west one is current
    assert_scans(rig.wait_scans(3)[2], 2, (60.5, 0.0, 0.0), 1)
    assert rig.node.ranger.target_index == 1 and rig.node.faults.total == 0


def test_malformed_input_is_counted_and_dropped(rig):
    bad_quaternion = odom(0, 0.0, 10.0, 0.0)
    bad_quaternion.pose.pose.orientation.z = 0.5
    two_fields = RecordLayout([("reward", 1), ("extra", 1)]).message(np.zeros(2), stamp(0))
    for msg in (odom(0, math.nan, 10.0, 0.0), bad_quaternion, odom(0, 0.0, 10.0, 0.0, frame_id="robot1/odom")):
        rig.odom.publish(msg)
    for msg in (two_fields, reward(0, math.nan)):
        rig.reward.publish(msg)
    rig.wait_faults({"odom:non-finite position": 1, "odom:orientation not a unit quaternion": 1,
                     "odom:header.frame_id is not map": 1, f"reward:{REWARD.fault(two_fields)}": 1,
                     "reward:non-finite reward": 1})
    rig.frame(0, (0.0, 10.0, 0.0), 0.0)
    assert_scans(rig.wait_scans(1)[0], 0, (0.0, 10.0, 0.0), 0)


def test_a_missing_part_costs_its_frame_only_and_a_lone_reward_still_moves_the_target_on(rig):
    rig.odom.publish(odom(0, 0.0, 10.0, 0.0))  # its reward never comes
    rig.reward.publish(reward(1, CFG.reward_target))  # its odom never comes: an entry all the same
    rig.frame(2, (0.0, 10.0, 0.0), -1.0)
    (scans,) = rig.wait_scans(1)
    assert_scans(scans, 2, (0.0, 10.0, 0.0), 1)
    rig.wait_faults({"pairing:incomplete frame, superseded": 2})
    rig.reward.publish(reward(1, 0.0))
    rig.wait_faults({"pairing:incomplete frame, superseded": 2, "reward:late stamp": 1})


def test_a_world_published_again_starts_at_the_first_target(rig):
    rig.frame(0, (60.5, 0.0, 0.0), CFG.reward_target)
    rig.wait_scans(1)
    rig.world_publisher.publish(String(data=describe(CFG, default_course(), BOATS).to_json()))
    spin_until(rig.executor, lambda: rig.node.world.restarts == 1, 10.0, "the world again")
    rig.frame(0, (0.0, 10.0, 0.0), 0.0)
    assert_scans(rig.wait_scans(2)[1], 0, (0.0, 10.0, 0.0), 0)
