"""The real-boat path's nodes through an executor where their own packages' tests leave a gap: bag_recorder_node
given a message whose bytes carry no stamp counts it and records on.

Each node of the replay path is tested for valid input, malformed input counted and its timeouts: nmea_node,
odom_node, wind_node and rudder_node in src/sail_boat/test/ (a silent source, a replay waiting for its
subscribers, a stale heading or wind, the rudder's failsafe and lost measurement), chart_ranger_node in
src/sail_perception/test/, referee_node and world_node in src/sail_sim/test/, bag_recorder_node here and in
tests/test_teacher_bag_graph.py; the whole path in tests/test_hardware_replay.py and tests/test_demo.py.
"""

from __future__ import annotations

import json

from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.rosbag2 import Reader
from sail_bringup.nodes.bag_recorder_node import BagRecorderNode, reader_qos
from sail_common.clock import stamp_ns
from sail_common.qos import LATCHED
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from std_msgs.msg import String

BOAT = "robot1"


def test_the_recorder_counts_a_message_without_a_stamp_and_records_on(ros_context, executor, tmp_path):
    recorder = BagRecorderNode(context=ros_context, parameter_overrides=[
        Parameter("path", value=str(tmp_path / "bag")), Parameter("boats", value=[BOAT])])
    driver = Node("bag_driver", context=ros_context)
    for node in (recorder, driver):
        executor.add_node(node)
    odom = driver.create_publisher(Odometry, f"/{BOAT}/odom", reader_qos("stream", "realtime"))
    faults = MessageCollector(driver, String, "/sail_bag_recorder/input_faults", LATCHED)
    wait_for_count(executor, odom.get_subscription_count, 1, what="the recorder on the odom topic")
    odom.publish(b"\x00\x01\x00\x00")  # a CDR encapsulation header and nothing after it
    expected = {f"/{BOAT}/odom:not a CDR message that starts with a stamp (4 bytes)": 1}
    spin_until(executor, lambda: faults.messages and json.loads(faults.messages[-1].data) == expected, 10.0,
               f"the fault counts {expected}")
    good = Odometry()
    good.header.stamp.sec, good.header.stamp.nanosec = 3, 500
    odom.publish(good)
    spin_until(executor, lambda: recorder.message_count == 1, 10.0, "the good message recorded")
    recorder.close()
    with Reader(tmp_path / "bag") as reader:
        [(connection, timestamp, _)] = list(reader.messages())
    assert (connection.topic, timestamp) == (f"/{BOAT}/odom", stamp_ns(good.header.stamp))
