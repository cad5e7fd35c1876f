"""odom_node and wind_node through an executor: a synthesised NMEA log of a known track, replayed by nmea_node,
gives the track's odom in the lake's map and each frame's apparent wind; bad input is counted, not fatal."""

from __future__ import annotations

import json
import math
import os

from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_boat.nodes.nmea_node import NmeaNode
from sail_boat.nodes.odom_node import OdomNode
from sail_boat.nodes.wind_node import WindNode
from sail_boat.synth import circle_track, epoch_sentences, geodetic
from sail_common.clock import stamp_ns
from sail_common.messages import set_yaw, yaw_of_quaternion
from sail_common.qos import LATCHED, LOCKSTEP
from sail_common.testing import MessageCollector, spin_until
from sail_sim.core import Course, shipped_course
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus
from std_msgs.msg import String
import yaml

NS = f"/adapters_test_{os.getpid()}"
LAKE_FILE = shipped_course("course_lake_geo")
LAKE = Course.from_yaml(LAKE_FILE)
RELIABLE = Parameter("qos", value="reliable")
MOUNT_DEG = 12.0
WIND_BASE = (-7.0, 2.0)  # the apparent wind in base_link the instrument sees, turned by its mount
POSITION_TOLERANCE_M = 0.01


def instrument_reading() -> tuple[float, float]:
    """The air velocity in the instrument's axes that is WIND_BASE in the boat's (the mount turned back)."""
    a = math.radians(-MOUNT_DEG)
    return (math.cos(a) * WIND_BASE[0] - math.sin(a) * WIND_BASE[1],
            math.sin(a) * WIND_BASE[0] + math.cos(a) * WIND_BASE[1])


def faults_of(collector) -> dict:
    return json.loads(collector.messages[-1].data) if collector.messages else {}


def test_a_replayed_track_gives_its_odom_in_the_lake_map_and_each_frame_its_wind(ros_context, executor, tmp_path):
    points = circle_track(80, 0.1, 2.5, math.radians(4.0), leeway_rad=math.radians(-6.0), start=tuple(LAKE.starts[1]))
    log = tmp_path / "track.nmea"
    log.write_text("".join(f"{line}\r\n" for p in points
                           for line in epoch_sentences(p, LAKE.datum, wind=instrument_reading())))
    probe = Node("adapters_probe", context=ros_context, namespace=NS)
    executor.add_node(probe)
    odom = MessageCollector(probe, Odometry, "odom", LOCKSTEP)
    wind = MessageCollector(probe, Vector3Stamped, "apparent_wind", LOCKSTEP)
    fixes = MessageCollector(probe, NavSatFix, "fix", LOCKSTEP)
    adapters = [OdomNode(context=ros_context, namespace=NS, parameter_overrides=[
                    RELIABLE, Parameter("course_file", value=str(LAKE_FILE))]),
                WindNode(context=ros_context, namespace=NS, parameter_overrides=[
                    RELIABLE, Parameter("mount_offset_deg", value=MOUNT_DEG)])]
    for node in adapters:
        executor.add_node(node)
    for topic in ("fix", "heading", "vel", "wind/instrument"):
        spin_until(executor, lambda t=topic: probe.count_subscribers(f"{NS}/{t}") >= 1, 10.0, f"a reader of {topic}")
    nmea = NmeaNode(context=ros_context, namespace=NS, parameter_overrides=[
        RELIABLE, Parameter("source", value="file"), Parameter("file", value=str(log)),
        Parameter("replay", value="fast"), Parameter("replay_lines_per_poll", value=4),  # an epoch per poll
        Parameter("poll_rate_hz", value=200.0)])
    executor.add_node(nmea)
    odom.wait(executor, 80, timeout_s=30.0)
    wind.wait(executor, 80, timeout_s=30.0)
    for point, msg in zip(points, odom.messages, strict=True):
        pose, twist = msg.pose.pose, msg.twist.twist
        assert math.hypot(pose.position.x - point.x_m, pose.position.y - point.y_m) < POSITION_TOLERANCE_M
        assert yaw_of_quaternion(pose.orientation) == pytest.approx(point.yaw_rad, abs=math.radians(0.006))
        assert twist.linear.x == pytest.approx(2.5 * math.cos(math.radians(6.0)), abs=2e-3)
        assert twist.linear.y == pytest.approx(-2.5 * math.sin(math.radians(6.0)), abs=2e-3)  # leeway to starboard
        assert (msg.header.frame_id, msg.child_frame_id) == ("map", f"{NS.strip('/')}/base_link")
    fixes.wait(executor, 80)
    assert [stamp_ns(o.header.stamp) for o in odom.messages] == [stamp_ns(f.header.stamp) for f in fixes.messages]
    assert [stamp_ns(w.header.stamp) for w in wind.messages] == [stamp_ns(o.header.stamp) for o in odom.messages]
    for msg in wind.messages:
        assert (msg.vector.x, msg.vector.y) == (pytest.approx(WIND_BASE[0], abs=2e-3),
                                                pytest.approx(WIND_BASE[1], abs=2e-3))
        assert msg.header.frame_id == f"{NS.strip('/')}/base_link"
    assert all(not node.faults.counts for node in (*adapters, nmea))


class Feeder:
    """Publishes fixes, headings, velocities and instrument winds by hand; collects the adapters' outputs."""

    def __init__(self, ros_context, executor):
        self.executor = executor
        self.node = Node("adapters_feeder", context=ros_context, namespace=NS)
        executor.add_node(self.node)
        self.fix = self.node.create_publisher(NavSatFix, "fix", LOCKSTEP)
        self.heading = self.node.create_publisher(Imu, "heading", LOCKSTEP)
        self.vel = self.node.create_publisher(TwistStamped, "vel", LOCKSTEP)
        self.wind = self.node.create_publisher(Vector3Stamped, "wind/instrument", LOCKSTEP)
        self.odom_out = self.node.create_publisher(Odometry, "odom", LOCKSTEP)
        self.odom = MessageCollector(self.node, Odometry, "odom", LOCKSTEP)
        self.apparent = MessageCollector(self.node, Vector3Stamped, "apparent_wind", LOCKSTEP)

    def stamped(self, msg, t_s: float):
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(t_s), int(round((t_s % 1.0) * 1e9))
        return msg

    def send_fix(self, t_s: float, lat: float, lon: float, status: int = NavSatStatus.STATUS_FIX) -> None:
        msg = self.stamped(NavSatFix(latitude=lat, longitude=lon), t_s)
        msg.status.status = status
        self.fix.publish(msg)

    def send_heading(self, t_s: float, yaw: float, w: float | None = None) -> None:
        msg = self.stamped(Imu(), t_s)
        set_yaw(msg.orientation, yaw)
        if w is not None:
            msg.orientation.w = w
        msg.angular_velocity_covariance[0] = -1.0
        self.heading.publish(msg)

    def wait_readers(self, node) -> None:
        for pub in (self.fix, self.heading, self.vel, self.wind, self.odom_out):
            spin_until(self.executor, lambda p=pub: p.get_subscription_count() >= 1 or not self._reads(node, p),
                       10.0, f"{node.get_name()} reading {pub.topic_name}")

    @staticmethod
    def _reads(node, publisher) -> bool:
        return any(s.topic_name == publisher.topic_name for s in node.subscriptions)


def faults_collector(feeder, name: str):
    return MessageCollector(feeder.node, String, f"{NS}/{name}/input_faults", LATCHED)


def test_the_odom_adapter_counts_bad_fixes_headings_and_velocities(ros_context, executor):
    feeder = Feeder(ros_context, executor)
    node = OdomNode(context=ros_context, namespace=NS, parameter_overrides=[
        RELIABLE, Parameter("datum_lat_deg", value=LAKE.datum[0]), Parameter("datum_lon_deg", value=LAKE.datum[1]),
        Parameter("max_heading_age_s", value=0.5)])
    executor.add_node(node)
    faults = faults_collector(feeder, "sail_boat_odom")
    feeder.wait_readers(node)
    lat, lon = LAKE.datum
    feeder.send_fix(10.0, lat, lon, status=NavSatStatus.STATUS_NO_FIX)
    feeder.send_fix(10.0, math.nan, lon)
    feeder.send_fix(10.0, 95.0, lon)
    feeder.send_heading(10.0, 0.3, w=0.5)  # not a unit quaternion
    feeder.send_heading(10.0, math.nan)  # nor is one of NaN
    feeder.vel.publish(feeder.stamped(TwistStamped(), 10.0))
    bad_vel = feeder.stamped(TwistStamped(), 10.0)
    bad_vel.twist.linear.x = math.inf
    feeder.vel.publish(bad_vel)
    expected = {"fix:no fix": 1, "fix:non-finite position": 1, "fix:position out of range": 1,
                "heading:orientation not a unit quaternion": 2, "vel:non-finite velocity": 1}
    spin_until(executor, lambda: faults_of(faults) == expected, 10.0, f"the fault counts {expected}")
    feeder.send_fix(11.0, lat, lon)  # no heading at all: it waits
    feeder.send_fix(12.0, *geodetic(circle_track(1, 1.0, 0.0, 0.0, start=(30.0, -40.0, 0.0))[0], LAKE.datum))
    expected["fix:no heading within max_heading_age_s"] = 1  # the first gave up at the second
    spin_until(executor, lambda: faults_of(faults) == expected, 10.0, f"the fault counts {expected}")
    feeder.send_heading(12.2, 0.3)  # the second takes the heading 0.2 s after it
    msg = feeder.odom.wait(executor, 1)[0]
    assert (msg.pose.pose.position.x, msg.pose.pose.position.y) == (pytest.approx(30.0, abs=1e-6),
                                                                   pytest.approx(-40.0, abs=1e-6))
    assert yaw_of_quaternion(msg.pose.pose.orientation) == pytest.approx(0.3)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 0)  # the fix's stamp
    feeder.send_fix(13.0, lat, lon)
    feeder.send_heading(13.6, 0.3)  # 0.6 s after the fix: too late for it
    spin_until(executor, lambda: faults_of(faults).get("fix:no heading within max_heading_age_s") == 2, 10.0,
               "a fix without a heading near it counted")
    assert len(feeder.odom.messages) == 1


def test_the_odom_adapter_needs_a_datum(ros_context, tmp_path):
    no_datum = tmp_path / "plain.yaml"
    no_datum.write_text(yaml.safe_dump({k: v for k, v in LAKE.to_dict().items() if k != "datum"}))
    cases = [([], "comes from a course_file"), ([Parameter("course_file", value=str(no_datum))], "has no datum"),
             ([Parameter("course_file", value=str(tmp_path / "none.yaml"))], "cannot read the course"),
             ([Parameter("datum_lat_deg", value=53.0)], "give both"),
             ([Parameter("datum_lat_deg", value=93.0), Parameter("datum_lon_deg", value=0.0)], "outside")]
    for params, reason in cases:
        with pytest.raises(InvalidParameterValueException, match=reason):
            OdomNode(context=ros_context, namespace=NS, parameter_overrides=params)


def test_the_wind_adapter_stamped_with_its_readings_and_its_faults(ros_context, executor):
    feeder = Feeder(ros_context, executor)
    node = WindNode(context=ros_context, namespace=NS, parameter_overrides=[
        RELIABLE, Parameter("stamp_with", value="reading"), Parameter("mount_offset_deg", value=90.0),
        Parameter("speed_scale", value=2.0)])
    executor.add_node(node)
    faults = faults_collector(feeder, "sail_boat_wind")
    feeder.wait_readers(node)
    reading = feeder.stamped(Vector3Stamped(), 7.25)
    reading.vector.x = -3.0
    feeder.wind.publish(reading)
    out = feeder.apparent.wait(executor, 1)[0]
    assert (out.vector.x, out.vector.y) == (pytest.approx(0.0, abs=1e-12), pytest.approx(-6.0))
    assert (out.header.stamp.sec, out.header.stamp.nanosec) == (7, 250_000_000)
    for x in (math.nan, 500.0):
        bad = feeder.stamped(Vector3Stamped(), 8.0)
        bad.vector.x = x
        feeder.wind.publish(bad)
    expected = {"wind/instrument:non-finite wind": 1, "wind/instrument:faster than 100 m/s": 1}
    spin_until(executor, lambda: faults_of(faults) == expected, 10.0, f"the fault counts {expected}")


def test_the_wind_adapter_gives_a_frame_no_stale_wind(ros_context, executor):
    feeder = Feeder(ros_context, executor)
    node = WindNode(context=ros_context, namespace=NS,
                    parameter_overrides=[RELIABLE, Parameter("max_age_s", value=1.0)])
    executor.add_node(node)
    faults = faults_collector(feeder, "sail_boat_wind")
    feeder.wait_readers(node)
    reading = feeder.stamped(Vector3Stamped(), 5.0)
    reading.vector.x, reading.vector.y = -4.0, 1.0
    feeder.wind.publish(reading)
    spin_until(executor, lambda: node.frames._reading is not None, 10.0, "the reading taken")
    for t in (5.5, 5.5, 7.0):  # a frame, the same frame again, a frame 2 s after the reading
        feeder.odom_out.publish(feeder.stamped(Odometry(), t))
    expected = {"odom:frame stamp not after the last frame's": 1, "odom:no wind reading within max_age_s": 1}
    spin_until(executor, lambda: faults_of(faults) == expected, 10.0, f"the fault counts {expected}")
    assert [(m.vector.x, m.vector.y, m.header.stamp.nanosec) for m in feeder.apparent.messages] == \
        [(-4.0, 1.0, 500_000_000)]
