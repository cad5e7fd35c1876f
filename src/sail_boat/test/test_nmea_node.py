"""nmea_node through an executor: sentences from a UDP port, a serial port (a pseudo-terminal) and a file to
NavSatFix, Imu, TwistStamped and Vector3Stamped; bad lines and a silent source counted on ~/input_faults; a file's
replay waits for its subscribers, stamped with the log's clock on request; bad parameters refused."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
import socket
import sys
import tty

from geometry_msgs.msg import TwistStamped, Vector3Stamped
import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sail_boat.core.nmea import KNOT_MPS, checksum
from sail_boat.nodes.nmea_node import NmeaNode
from sail_boat.synth import circle_track, epoch_sentences, gga, hdt, mwv, vtg
from sail_common.clock import stamp_ns
from sail_common.messages import yaw_of_quaternion
from sail_common.qos import LATCHED, LOCKSTEP
from sail_common.testing import MessageCollector, spin_until
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus
from std_msgs.msg import String, UInt64

NS = f"/nmea_test_{os.getpid()}"
PREFIX = NS.strip("/") + "/"
DATUM = (53.567, 10.005)
RELIABLE = [Parameter("qos", value="reliable"), Parameter("poll_rate_hz", value=200.0)]


class Probe:
    """Collects what the node publishes, and its fault counts."""

    def __init__(self, ros_context, executor):
        self.executor = executor
        self.node = Node("nmea_probe", context=ros_context, namespace=NS)
        executor.add_node(self.node)
        self.fix = MessageCollector(self.node, NavSatFix, "fix", LOCKSTEP)
        self.heading = MessageCollector(self.node, Imu, "heading", LOCKSTEP)
        self.vel = MessageCollector(self.node, TwistStamped, "vel", LOCKSTEP)
        self.wind = MessageCollector(self.node, Vector3Stamped, "wind/instrument", LOCKSTEP)
        self.faults = MessageCollector(self.node, String, f"{NS}/sail_nmea/input_faults", LATCHED)

    def fault_counts(self) -> dict:
        return json.loads(self.faults.messages[-1].data) if self.faults.messages else {}

    def wait_faults(self, expected: dict, timeout_s: float = 10.0) -> None:
        spin_until(self.executor, lambda: self.fault_counts() == expected, timeout_s, f"fault counts {expected}")


def start(ros_context, executor, params) -> NmeaNode:
    node = NmeaNode(context=ros_context, namespace=NS, parameter_overrides=RELIABLE + params)
    executor.add_node(node)
    return node


def udp_rig(ros_context, executor):
    probe = Probe(ros_context, executor)
    node = start(ros_context, executor, [Parameter("source", value="udp"), Parameter("udp_port", value=0)])
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for collector in (probe.fix, probe.heading, probe.vel, probe.wind):
        spin_until(executor, lambda c=collector: c.subscription.get_publisher_count() == 1, 10.0, "the node's topics")
    return probe, node, sender


def send(sender, node, lines: list[str]) -> None:
    sender.sendto("\r\n".join(lines).encode() + b"\r\n", ("127.0.0.1", node.source.port))


def test_an_epoch_from_udp_gives_each_message_in_its_frame_and_units(ros_context, executor):
    probe, node, sender = udp_rig(ros_context, executor)
    assert node.source.address == "127.0.0.1"  # only this machine may send, by default
    point = circle_track(1, 0.1, 3.0, 0.0, leeway_rad=0.0, start=(120.0, -80.0, math.radians(30.0)))[0]
    send(sender, node, epoch_sentences(point, DATUM, wind=(-6.0, 2.5)))
    for collector in (probe.fix, probe.heading, probe.vel, probe.wind):
        collector.wait(executor, 1)
    fix, heading, vel, wind = (c.messages[0] for c in (probe.fix, probe.heading, probe.vel, probe.wind))
    assert fix.header.frame_id == f"{PREFIX}gps" and fix.status.status == NavSatStatus.STATUS_FIX
    assert fix.status.service == NavSatStatus.SERVICE_GPS
    assert fix.altitude == pytest.approx(52.0)  # 12 m above the geoid + 40 m of geoid above the ellipsoid
    assert fix.position_covariance_type == NavSatFix.COVARIANCE_TYPE_APPROXIMATED
    assert fix.position_covariance[0] == pytest.approx((0.8 * 3.0) ** 2)  # HDOP 0.8 x uere_m 3
    assert heading.header.frame_id == f"{PREFIX}base_link"
    assert yaw_of_quaternion(heading.orientation) == pytest.approx(math.radians(30.0), abs=1e-4)
    assert heading.orientation_covariance[8] == pytest.approx(math.radians(1.0) ** 2)
    assert heading.angular_velocity_covariance[0] == -1.0 and heading.linear_acceleration_covariance[0] == -1.0
    assert (vel.twist.linear.x, vel.twist.linear.y) == (pytest.approx(point.east_mps, abs=1e-3),
                                                       pytest.approx(point.north_mps, abs=1e-3))
    assert wind.header.frame_id == f"{PREFIX}wind_sensor"
    assert (wind.vector.x, wind.vector.y) == (pytest.approx(-6.0, abs=1e-3), pytest.approx(2.5, abs=1e-3))
    stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in (fix, heading, vel, wind)}
    assert len(stamps) == 1 and stamps != {(0, 0)}  # all read in one poll: stamped alike, with the node's clock
    assert probe.fault_counts() == {}


def test_bad_lines_are_counted_and_the_node_reads_on(ros_context, executor):
    probe, node, sender = udp_rig(ros_context, executor)
    good = hdt(0.5)
    send(sender, node, [good[:-2] + "00", "garbage", checksum("GPXYZ,1,2"), checksum("HEHDT,nan,T"),
                        checksum("GPGGA,123519,,,,,0,00,,,M,,M,,"), "$" + "A" * 300])
    sender.sendto(b"$HEHDT,1\xff.0,T*00\r\n", ("127.0.0.1", node.source.port))
    probe.wait_faults({"nmea:bad checksum": 1, "nmea:no sentence (does not start with $)": 1,
                       "nmea:unknown sentence type": 1, "HDT:non-finite heading": 1, "GGA:no fix": 1,
                       "nmea:line too long": 1, "nmea:not ASCII": 1})
    assert probe.heading.messages == [] and probe.fix.messages == []
    send(sender, node, [good])
    probe.heading.wait(executor, 1)


def test_a_serial_port_delivers_lines_split_anywhere(ros_context, executor):
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        probe = Probe(ros_context, executor)
        node = start(ros_context, executor, [Parameter("source", value="serial"),
                                             Parameter("serial_port", value=os.ttyname(slave)),
                                             Parameter("baud_rate", value=38400)])
        spin_until(executor, lambda: probe.vel.subscription.get_publisher_count() == 1, 10.0, "the node's topics")
        spin_until(executor, lambda: node.source._serial is not None, 10.0, "the port open")  # opening flushes it
        line = (vtg(1.0, 2.0) + "\r\n").encode()
        os.write(master, b"\r\n" + line[:7])
        executor.spin_once(timeout_sec=0.05)
        os.write(master, line[7:] + b"x" * 500)  # then a line that never ends
        probe.vel.wait(executor, 1)
        os.write(master, b"\r\n" + (mwv(-3.0, 0.0) + "\r\n").encode())
        probe.wind.wait(executor, 1)
        probe.wait_faults({"nmea:line too long": 1})
    finally:
        os.close(master)
        os.close(slave)
    vel = probe.vel.messages[0].twist.linear
    assert (vel.x, vel.y) == (pytest.approx(1.0, abs=1e-3), pytest.approx(2.0, abs=1e-3))


def test_a_missing_serial_port_is_retried_not_fatal(ros_context, executor):
    node = start(ros_context, executor, [Parameter("source", value="serial"),
                                         Parameter("serial_port", value="/dev/nonexistent_gnss")])
    spin_until(executor, lambda: node.source.error is not None, 10.0, "the failed open")
    assert "/dev/nonexistent_gnss" in node.source.error


def test_a_file_replayed_as_fast_as_possible_gives_every_fix_in_order(ros_context, executor, tmp_path):
    points = circle_track(50, 0.2, 2.0, math.radians(3.0))
    path = tmp_path / "log.nmea"
    path.write_text("".join(line + "\r\n" for p in points for line in epoch_sentences(p, DATUM)) + "$GPGGA,trunc")
    probe = Probe(ros_context, executor)
    node = start(ros_context, executor, [Parameter("source", value="file"), Parameter("file", value=str(path)),
                                         Parameter("replay", value="fast"),
                                         Parameter("replay_lines_per_poll", value=3)])
    assert not node.source._pacer.paced
    probe.fix.wait(executor, 50)
    spin_until(executor, lambda: node.timer.is_canceled(), 10.0, "the end of the replay")
    lats = [m.latitude for m in probe.fix.messages]
    assert lats == sorted(lats, reverse=lats[0] > lats[-1]) and len(lats) == 50  # in the file's order
    assert lats[0] == pytest.approx(DATUM[0], abs=1e-9)
    probe.wait_faults({"nmea:no checksum": 1})
    assert node.source.lines_read == 50 * 3 + 1


def test_a_file_replay_waits_for_a_subscriber_of_each_topic_and_keeps_the_recorded_pace(ros_context, executor,
                                                                                         tmp_path):
    path = tmp_path / "log.nmea"
    path.write_text(gga(100.0, *DATUM) + "\n")
    node = start(ros_context, executor, [Parameter("source", value="file"), Parameter("file", value=str(path)),
                                         Parameter("replay_wait_s", value=600.0)])
    assert node.source._pacer.paced  # the default
    for _ in range(20):
        executor.spin_once(timeout_sec=0.01)
    assert node.started_s is None and node.source.lines_read == 0  # nobody listens yet: nothing is read
    probe = Probe(ros_context, executor)
    [fix] = probe.fix.wait(executor, 1)
    assert fix.latitude == pytest.approx(DATUM[0]) and node.started_s is not None
    spin_until(executor, lambda: node.timer.is_canceled(), 10.0, "the end of a one-line replay")


def test_without_subscribers_a_replay_starts_after_replay_wait_s(ros_context, executor, tmp_path):
    path = tmp_path / "log.nmea"
    path.write_text(gga(100.0, *DATUM) + "\n" + hdt(0.5) + "\n")
    node = start(ros_context, executor, [Parameter("source", value="file"), Parameter("file", value=str(path)),
                                         Parameter("replay", value="fast"), Parameter("replay_wait_s", value=0.2)])
    spin_until(executor, lambda: node.timer.is_canceled(), 10.0, "the replay, read to its end without a listener")
    assert node.source.lines_read == 2 and node.started_s - node._created_s >= 0.2


def test_the_logs_clock_stamps_each_reading_with_its_time_in_the_log_and_goes_out_on_clock(ros_context, executor,
                                                                                           tmp_path):
    points = circle_track(30, 0.1, 2.0, math.radians(3.0), start=(0.0, 0.0, 0.0))
    path = tmp_path / "log.nmea"
    path.write_text("".join(line + "\n" for p in points for line in epoch_sentences(p, DATUM)))  # GGA last
    probe = Probe(ros_context, executor)
    clock = MessageCollector(probe.node, Clock, "/clock", LOCKSTEP)
    done = MessageCollector(probe.node, UInt64, f"{NS}/sail_nmea/replay_done", LATCHED)
    node = start(ros_context, executor, [Parameter("source", value="file"), Parameter("file", value=str(path)),
                                         Parameter("replay", value="fast"), Parameter("log_clock", value=True),
                                         Parameter("replay_lines_per_poll", value=3)])  # within the queues' depth
    done.wait(executor, 1)
    assert done.messages[0].data == node.source.lines_read == 30 * 3  # HDT, VTG, GGA
    probe.fix.wait(executor, 30)
    probe.heading.wait(executor, 30)
    clock.wait(executor, 30)
    tenths = [round(stamp_ns(m.header.stamp) / 1e8) for m in probe.fix.messages]
    assert tenths == list(range(30))  # a fix at its GGA's time after the first: 0.0, 0.1, ... s, however fast
    # A heading read before its epoch's GGA has the time of the line before it (the first epoch's: 0).
    assert [round(stamp_ns(m.header.stamp) / 1e8) for m in probe.heading.messages] == [0, *range(29)]
    assert [stamp_ns(m.clock) for m in clock.messages] == [stamp_ns(m.header.stamp) for m in probe.fix.messages]


def test_a_silent_source_is_counted_once_per_silence(ros_context, executor):
    probe = Probe(ros_context, executor)
    node = start(ros_context, executor, [Parameter("source", value="udp"), Parameter("udp_port", value=0),
                                         Parameter("silence_timeout_s", value=0.2)])
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.wait_faults({"nmea:source silent": 1})  # nothing since the start
    send(sender, node, [hdt(0.5)])
    spin_until(executor, lambda: not node.silent, 10.0, "lines again")
    probe.wait_faults({"nmea:source silent": 2})  # silent once more
    assert len(probe.heading.wait(executor, 1)) == 1


def test_knots_on_the_wire_are_metres_per_second_on_vel(ros_context, executor):
    probe, node, sender = udp_rig(ros_context, executor)
    send(sender, node, [checksum("GPVTG,090.0,T,,M,10.0,N,18.5,K,A")])
    vel = probe.vel.wait(executor, 1)[0].twist.linear
    assert (vel.x, vel.y) == (pytest.approx(10.0 * KNOT_MPS), pytest.approx(0.0, abs=1e-9))  # due east


def test_bad_parameters_are_refused_at_start(ros_context, tmp_path):
    cases = [([Parameter("source", value="file")], "source file needs a file"),
             ([Parameter("source", value="file"), Parameter("file", value=str(tmp_path / "none.nmea"))],
              "cannot open"),
             ([Parameter("source", value="tcp")], "not among"),
             ([Parameter("source", value="udp"), Parameter("udp_port", value=0), Parameter("log_clock", value=True)],
              "needs source file"),
             ([Parameter("fix_sentences", value=["VTG"])], "not among"),
             ([Parameter("replay_rate", value=0.0)], "replay_rate")]
    for params, reason in cases:
        with pytest.raises(InvalidParameterValueException, match=reason):
            NmeaNode(context=ros_context, namespace=NS, parameter_overrides=params)
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    try:
        with pytest.raises(InvalidParameterValueException, match="cannot open"):
            NmeaNode(context=ros_context, namespace=NS, parameter_overrides=[
                Parameter("source", value="udp"), Parameter("udp_port", value=taken.getsockname()[1])])
    finally:
        taken.close()


def test_the_executable_reads_the_shipped_parameters_and_refuses_a_bad_one_in_one_line(launch):
    config = Path(__file__).resolve().parents[1] / "config" / "boat.yaml"
    proc = launch.start([sys.executable, "-m", "sail_boat.nodes.nmea_node", "--ros-args", "-r", f"__ns:={NS}",
                         "--params-file", str(config), "-p", "source:=file"], name="nmea_node")
    assert proc.wait(timeout=60) == 2
    errors = [line for line in launch.log(proc).splitlines() if line.startswith("error: ")]
    assert len(errors) == 1 and "source file needs a file" in errors[0]
