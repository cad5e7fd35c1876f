"""session_bag: every topic of a session written as a rosbag2 bag (MCAP and sqlite3) and read back with rosbags:
each message's bytes, type and timestamp, the type's Jazzy hash and the offered QoS are what was written."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
import time

import numpy as np
import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import Reader
from sail_bringup.nodes.bag_recorder_node import BagRecorderNode, message_class
from sail_bringup.session_bag import TYPESTORE, SessionBagWriter, cdr_stamp_ns, offered_qos, session_topics
from sail_common.clock import frame_stamp, stamp_ns
from sail_common.records import REWARD
import yaml

BOATS = ("teacher", "robot1")


def installed_hash(msgtype: str) -> str:
    """The RIHS01 hash of the installed interface (share/<package>/msg/<Type>.json, as rosidl generates it)."""
    package, kind, name = msgtype.split("/")
    # <prefix>/lib/pythonX.Y/site-packages/<package>/__init__.py -> <prefix>/share/<package>
    share = Path(importlib.util.find_spec(package).origin).parents[4] / "share" / package
    hashes = json.loads((share / kind / f"{name}.json").read_text())["type_hashes"]
    return next(h["hash_string"] for h in hashes if h["type_name"] == msgtype)


def sample(topic, k: int):
    """Message k of a topic, with values of its own (its stamp is frame k's when it has one)."""
    msg = message_class(topic.msgtype)()
    stamp = frame_stamp(k, 40.0)
    if topic.msgtype == "rosgraph_msgs/msg/Clock":
        msg.clock = stamp
    elif hasattr(msg, "header"):
        msg.header.stamp = stamp
        msg.header.frame_id = f"{topic.name}/{k}"
    if topic.msgtype == "sensor_msgs/msg/PointCloud2":
        msg = REWARD.message(np.array([k - 0.5]), stamp)
    elif topic.msgtype == "std_msgs/msg/String":
        msg.data = f"{topic.name} {k}"
    elif topic.msgtype == "std_msgs/msg/Bool":
        msg.data = bool(k % 2)
    elif topic.msgtype == "nav_msgs/msg/Odometry":
        msg.twist.twist.angular.z = 0.1 * k
    elif topic.msgtype == "sensor_msgs/msg/LaserScan":
        msg.ranges = [float(k), float("inf")]
    elif topic.msgtype == "std_msgs/msg/Float64MultiArray":
        msg.data = [float(k), 1.5]  # as the agent publishes it: [step, summed reward]
    return msg


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_every_session_topic_round_trips_through_a_bag(tmp_path, storage):
    topics = session_topics(BOATS)
    written = {}
    bag = SessionBagWriter(tmp_path / "bag", storage)
    for topic in topics:
        bag.add(topic, "lockstep")
    for k in range(3):
        for topic in topics:
            msg = sample(topic, k)
            timestamp = stamp_ns(frame_stamp(k, 40.0))
            data = serialize_message(msg)
            assert not topic.stamped or cdr_stamp_ns(data) == timestamp
            bag.write(topic.name, timestamp, data)
            written.setdefault(topic.name, []).append((timestamp, data, msg))
    bag.close()

    metadata = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert metadata["version"] == 9 and metadata["storage_identifier"] == storage
    assert metadata["message_count"] == 3 * len(topics)
    with Reader(tmp_path / "bag") as reader:
        by_topic = {c.topic: c for c in reader.connections}
        assert sorted(by_topic) == sorted(t.name for t in topics)
        for topic in topics:
            c = by_topic[topic.name]
            assert c.msgtype == topic.msgtype
            assert c.digest == TYPESTORE.hash_rihs01(topic.msgtype) == installed_hash(topic.msgtype)
            assert c.ext.offered_qos_profiles == [offered_qos(topic.qos, "lockstep")]
        read = {}
        for c, timestamp, data in reader.messages():
            read.setdefault(c.topic, []).append((timestamp, bytes(data)))
            TYPESTORE.deserialize_cdr(data, c.msgtype)  # rosbags reads what rclpy wrote
    for topic in topics:
        assert read[topic.name] == [(t, d) for t, d, _ in written[topic.name]], topic.name
        for (_, data), (_, _, msg) in zip(read[topic.name], written[topic.name], strict=True):
            assert deserialize_message(data, message_class(topic.msgtype)) == msg


def test_the_topic_table_names_each_boats_streams_commands_and_the_world():
    names = {t.name: t for t in session_topics(["teacher"])}
    for name in ("/clock", "/world_description", "/wind", "/teacher/state", "/teacher/reward", "/teacher/odom",
                 "/teacher/scan/target", "/teacher/cmd_vel", "/teacher/event", "/teacher/anchored"):
        assert name in names
    assert names["/world_description"].qos == "latched" and not names["/world_description"].stamped
    assert names["/teacher/cmd_vel"].qos == "reliable" and names["/teacher/cmd_vel"].stamped
    realtime = offered_qos("stream", "realtime")
    assert realtime.reliability.name == "BEST_EFFORT" and realtime.depth == 5


def test_cdr_stamps_are_read_in_either_byte_order():
    little = bytes([0, 1, 0, 0]) + (3).to_bytes(4, "little") + (25).to_bytes(4, "little")
    big = bytes([0, 0, 0, 0]) + (3).to_bytes(4, "big") + (25).to_bytes(4, "big")
    assert cdr_stamp_ns(little) == cdr_stamp_ns(big) == 3_000_000_025
    with pytest.raises(ValueError):
        cdr_stamp_ns(b"\x00\x01\x00\x00")


def test_a_bag_is_never_written_over(ros_context, tmp_path):
    (tmp_path / "bag").mkdir()
    from rclpy.parameter import Parameter

    with pytest.raises(InvalidParameterValueException, match="exists already"):
        BagRecorderNode(context=ros_context, parameter_overrides=[Parameter("path", value=str(tmp_path / "bag"))])
    with pytest.raises(InvalidParameterValueException, match="path must name"):
        BagRecorderNode(context=ros_context)


def lockstep_recorder_of_boat_a(ros_context, executor, tmp_path):
    """A lockstep recorder of boat ``a``'s session and a peer node, both on ``executor``."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    recorder = BagRecorderNode(context=ros_context, parameter_overrides=[
        Parameter("path", value=str(tmp_path / "bag")), Parameter("boats", value=["a"]),
        Parameter("mode", value="lockstep")])
    peer = Node("peer", context=ros_context)
    executor.add_node(recorder)
    executor.add_node(peer)
    return recorder, peer


def test_the_recorder_is_ready_once_every_per_frame_topic_has_a_publisher(ros_context, executor, tmp_path):
    """~/ready (latched) says false, and turns true only when each stream and command topic it records has a
    matched publisher: the last one missing keeps it false."""
    from sail_bringup.nodes.bag_recorder_node import READY_TOPIC, reader_qos
    from sail_common.qos import LATCHED
    from sail_common.testing import MessageCollector, spin_until, wait_for_count
    from std_msgs.msg import Bool

    recorder, peer = lockstep_recorder_of_boat_a(ros_context, executor, tmp_path)
    said = MessageCollector(peer, Bool, READY_TOPIC, LATCHED).messages
    spin_until(executor, lambda: said, 10.0, "the first ~/ready")
    per_frame = [t for t in session_topics(["a"]) if t.qos in ("stream", "reliable")]
    assert len(per_frame) == 10
    publishers = [peer.create_publisher(message_class(t.msgtype), t.name, reader_qos(t.qos, "lockstep"))
                  for t in per_frame[:-1]]
    for pub in publishers:
        wait_for_count(executor, pub.get_subscription_count, 1)
    stop = time.monotonic() + 0.3  # fifteen readiness checks
    while time.monotonic() < stop:
        executor.spin_once(timeout_sec=0.02)
    assert [m.data for m in said] == [False]
    last = per_frame[-1]
    peer.create_publisher(message_class(last.msgtype), last.name, reader_qos(last.qos, "lockstep"))
    spin_until(executor, lambda: len(said) == 2, 10.0, "~/ready true")
    assert [m.data for m in said] == [False, True]
    executor.remove_node(recorder)
    recorder.destroy_node()


def test_the_recorders_progress_is_the_newest_frame_every_stamped_stream_has_reached(ros_context, executor, tmp_path):
    """~/progress (a Clock) is published each time the least newest stamp over the stamped streams grows: a
    stream behind holds it (commands and unstamped streams do not count)."""
    from rosgraph_msgs.msg import Clock
    from sail_bringup.nodes.bag_recorder_node import PROGRESS_TOPIC, reader_qos
    from sail_common.qos import stream_qos
    from sail_common.testing import MessageCollector, spin_until, wait_for_count

    recorder, peer = lockstep_recorder_of_boat_a(ros_context, executor, tmp_path)
    progress = MessageCollector(peer, Clock, PROGRESS_TOPIC, stream_qos("lockstep")).messages
    streams = [t for t in session_topics(["a"]) if t.qos == "stream" and t.stamped]
    assert len(streams) == 8  # /clock, /wind and the boat's odom, wind, two scans, reward and state
    publishers = {t.name: peer.create_publisher(message_class(t.msgtype), t.name, reader_qos(t.qos, "lockstep"))
                  for t in streams + [t for t in session_topics(["a"]) if t.name == "/a/cmd_vel"]}
    for pub in publishers.values():
        wait_for_count(executor, pub.get_subscription_count, 1)
    wait_for_count(executor, lambda: recorder.count_subscribers(PROGRESS_TOPIC), 1)

    def send(name, frame):
        msg = message_class(next(t.msgtype for t in session_topics(["a"]) if t.name == name))()
        if name == "/clock":
            msg.clock = frame_stamp(frame, 40.0)
        else:
            msg.header.stamp = frame_stamp(frame, 40.0)
        publishers[name].publish(msg)

    for frame in range(3):
        for t in streams[:-1]:
            send(t.name, frame)
        send("/a/cmd_vel", frame)
    spin_until(executor, lambda: recorder.message_count == 3 * len(streams), 10.0, "the messages")
    assert progress == []  # the last stream has sent nothing
    send(streams[-1].name, 0)
    spin_until(executor, lambda: len(progress) == 1, 10.0, "progress to frame 0")
    send(streams[-1].name, 2)
    spin_until(executor, lambda: len(progress) == 2, 10.0, "progress to frame 2")
    assert [stamp_ns(m.clock) for m in progress] == [0, 50_000_000]
    executor.remove_node(recorder)
    recorder.destroy_node()
