"""nmea_node (node ``sail_nmea``): NMEA 0183 from a serial port, a UDP port or a file to the instruments' topics.

Polls its source at ``poll_rate_hz``; each sentence is parsed by ``sail_boat.core.nmea`` and published
stamped with the node's clock when its line was read: ``fix`` (sensor_msgs/NavSatFix), ``heading``
(sensor_msgs/Imu, the ENU yaw as its orientation), ``vel`` (TwistStamped, ENU velocity over ground) and
``wind/instrument`` (Vector3Stamped, the air velocity in the wind instrument's axes). A bad line is
dropped and counted on ``~/input_faults``, and so is a source silent for ``silence_timeout_s``. A file
replay starts once each of those topics has a subscriber (or after ``replay_wait_s``); with
``log_clock`` its lines are stamped with their time in the log, which goes out on ``/clock``; at its
end ``~/replay_done`` (latched) gives the lines read. Parameters are described in the package README.
"""

from __future__ import annotations

from dataclasses import dataclass
import sys

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sail_common.clock import NS_PER_S
from sail_common.faults import FaultCounter
from sail_common.params import ParamSpec, declare
from sail_common.qos import LATCHED
from sail_common.runtime import run
from sensor_msgs.msg import Imu, NavSatFix
from std_msgs.msg import UInt64

from sail_boat.core.lines import ReplayPacer
from sail_boat.core.nmea import (
    FIX_SENTENCES,
    LINE_TOPIC,
    VELOCITY_SENTENCES,
    Fix,
    GroundVelocity,
    Heading,
    InstrumentWind,
    NmeaConfig,
    Parsed,
    parse_bytes,
)
from sail_boat.nodes.common import QOS_CHOICES, QOS_DESCRIPTION, frame_prefix, stream_qos
from sail_boat.nodes.nmea_messages import (
    MessageSettings,
    fix_message,
    heading_message,
    velocity_message,
    wind_message,
)
from sail_boat.sources import FileSource, SerialSource, UdpSource

SOURCES = ("serial", "udp", "file")
REPLAY_MODES = ("recorded_pace", "fast")
TOPICS = {Fix: ("fix", NavSatFix, fix_message), Heading: ("heading", Imu, heading_message),
          GroundVelocity: ("vel", TwistStamped, velocity_message),
          InstrumentWind: ("wind/instrument", Vector3Stamped, wind_message)}
NMEA_DEFAULTS = NmeaConfig()

SPECS = [
    ParamSpec("source", "serial", "where the sentences come from", choices=SOURCES, read_only=True),
    ParamSpec("serial_port", "/dev/ttyUSB0", "the serial device (source serial)", read_only=True),
    ParamSpec("baud_rate", 4800, "the serial port's speed: 4800 is NMEA 0183's, 38400 its high-speed variant",
              low=300, high=4_000_000, read_only=True),
    ParamSpec("udp_address", "127.0.0.1", "the address the UDP port is bound to (0.0.0.0: every interface)",
              read_only=True),
    ParamSpec("udp_port", 10110, "the UDP port (10110: NMEA over IP's; 0: any free port, logged)",
              low=0, high=65535, read_only=True),
    ParamSpec("file", "", "a recorded NMEA log (source file)", read_only=True),
    ParamSpec("replay", "recorded_pace", "a file at the pace of its sentences' UTC times, or as fast as polled",
              choices=REPLAY_MODES, read_only=True),
    ParamSpec("replay_rate", 1.0, "recorded_pace's speed: 2 replays a file twice as fast as it was recorded",
              low=0.01, high=1000.0, read_only=True),
    ParamSpec("replay_lines_per_poll", 200, "lines of a file replayed per poll at most", low=1, high=100_000,
              read_only=True),
    ParamSpec("replay_wait_s", 10.0, "a file's replay starts once each output topic has a subscriber, or after "
              "this long (0: at once)", low=0.0, high=3600.0, read_only=True),
    ParamSpec("log_clock", False, "a file's readings stamped with their time in the log (s after its first timed "
              "sentence), published on /clock", read_only=True),
    ParamSpec("silence_timeout_s", 3.0, "no line from the source for this long is a fault (counted once per "
              "silence)", low=0.01, high=3600.0, read_only=True),
    ParamSpec("poll_rate_hz", 50.0, "how often the source is read", low=1.0, high=1000.0, read_only=True),
    ParamSpec("fix_sentences", list(FIX_SENTENCES), "the sentences whose positions are published on fix",
              choices=FIX_SENTENCES, read_only=True),
    ParamSpec("velocity_sentences", list(VELOCITY_SENTENCES), "the sentences whose velocity is published on vel",
              choices=VELOCITY_SENTENCES, read_only=True),
    ParamSpec("magnetic_variation_deg", 0.0, "east positive; for HDG sentences that carry none",
              low=-180.0, high=180.0, read_only=True),
    ParamSpec("require_checksum", True, "drop sentences without a checksum", read_only=True),
    ParamSpec("max_line_chars", NMEA_DEFAULTS.max_line_chars, "longer lines are dropped (NMEA allows 82)",
              low=16, high=4096, read_only=True),
    ParamSpec("frame_prefix", "", "prefix of the frame ids (gps, base_link, wind_sensor); '' = the namespace's",
              read_only=True),
    ParamSpec("uere_m", 3.0, "metres of horizontal error (1 sigma) per unit of HDOP, for the fix's covariance",
              low=0.0, high=1000.0, read_only=True),
    ParamSpec("heading_stddev_deg", 1.0, "the heading's standard deviation, for its covariance",
              low=0.0, high=180.0, read_only=True),
    ParamSpec("qos", "sensor_data", QOS_DESCRIPTION, choices=QOS_CHOICES, read_only=True),
]


@dataclass(frozen=True)
class NmeaSettings:
    source: str
    serial_port: str
    baud_rate: int
    udp_address: str
    udp_port: int
    file: str
    replay: str
    replay_rate: float
    replay_lines_per_poll: int
    replay_wait_s: float
    log_clock: bool
    silence_timeout_s: float
    poll_rate_hz: float
    fix_sentences: list
    velocity_sentences: list
    magnetic_variation_deg: float
    require_checksum: bool
    max_line_chars: int
    frame_prefix: str
    uere_m: float
    heading_stddev_deg: float
    qos: str


def log_time(seconds: float) -> Time:
    """A time in the log (seconds after its first timed sentence) as a stamp, in whole nanoseconds."""
    ns = round(seconds * NS_PER_S)
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


class NmeaNode(Node):
    def __init__(self, **kwargs):
        super().__init__("sail_nmea", **kwargs)
        self.source = None  # until opened: a node refused at start has none to close
        p = self.settings = declare(self, SPECS, NmeaSettings)
        if p.log_clock and p.source != "file":
            raise InvalidParameterValueException("log_clock", True, "the log's clock needs source file")
        self.config = NmeaConfig(tuple(p.fix_sentences), tuple(p.velocity_sentences), p.magnetic_variation_deg,
                                 p.require_checksum, p.max_line_chars)
        self.messages = MessageSettings(frame_prefix(self, p.frame_prefix), p.uere_m, p.heading_stddev_deg)
        self.faults = FaultCounter(self)
        qos = stream_qos(p.qos)
        self.publishers_by_reading = {kind: (self.create_publisher(msg_type, topic, qos), build)
                                      for kind, (topic, msg_type, build) in TOPICS.items()}
        self._clock_pub = self.create_publisher(ClockMsg, "/clock", qos) if p.log_clock else None
        self._clock_s: float | None = None  # the log time last published on /clock
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.source = self._open_source()
        self._done_pub = self.create_publisher(UInt64, "~/replay_done", LATCHED) if self._replays else None
        self._reported_error: str | None = None
        self._created_s = self._steady_s()
        self.started_s = None if self._replays else self._created_s  # when lines began to be read
        self._last_line_s = self._created_s
        self.silent = False
        self.timer = self.create_timer(1.0 / p.poll_rate_hz, self.poll, clock=self._steady)
        self.get_logger().info(f"reading NMEA 0183 from {self.source.describe()}"
                               + (", stamped with the log's clock (on /clock)" if p.log_clock else ""))

    @property
    def _replays(self) -> bool:
        return isinstance(self.source, FileSource)

    def _steady_s(self) -> float:
        return self._steady.now().nanoseconds * 1e-9

    def _open_source(self):
        p = self.settings

        def parse(raw):
            return parse_bytes(raw, self.config)

        try:
            if p.source == "serial":
                return SerialSource(p.serial_port, p.baud_rate, parse, p.max_line_chars)
            if p.source == "udp":
                return UdpSource(p.udp_address, p.udp_port, parse, p.max_line_chars)
            if not p.file:
                raise InvalidParameterValueException("file", p.file, "source file needs a file to replay")
            pacer = ReplayPacer(paced=p.replay == "recorded_pace", rate=p.replay_rate)
            return FileSource(p.file, pacer, parse, p.max_line_chars, p.replay_lines_per_poll)
        except OSError as exc:
            name = {"udp": "udp_port", "file": "file"}[p.source]
            raise InvalidParameterValueException(name, getattr(p, name), f"cannot open: {exc}") from None

    def poll(self) -> None:
        """Read what the source has; publish each reading stamped with the time it was read (or its log time)."""
        now_s = self._steady_s()
        if self.started_s is None and not self._start_replay(now_s):
            return
        if self.settings.log_clock:
            timed = self.source.read_timed(now_s)
            for parsed, time_s in timed:
                self._publish_log_line(parsed, time_s)
        else:
            timed = self.source.read(now_s)
            stamp = self.get_clock().now().to_msg()
            for parsed in timed:
                self.publish_parsed(parsed, stamp)
        self._watch_silence(now_s, bool(timed))
        self._report_source()

    def _start_replay(self, now_s: float) -> bool:
        """Whether the file's replay may start: every output has a subscriber, or ``replay_wait_s`` has passed."""
        unheard = [pub.topic_name for pub, _ in self.publishers_by_reading.values()
                   if pub.get_subscription_count() == 0]
        waited_s = now_s - self._created_s
        if unheard and waited_s < self.settings.replay_wait_s:
            return False
        self.started_s = self._last_line_s = now_s
        self.get_logger().info(f"replay starts after {waited_s:.1f} s: "
                               + (f"no subscriber of {unheard}" if unheard else "every topic has a subscriber"))
        return True

    def _publish_log_line(self, parsed: Parsed, time_s: float) -> None:
        stamp = log_time(time_s)
        if time_s != self._clock_s:  # the time first, then what happened at it
            self._clock_s = time_s
            self._clock_pub.publish(ClockMsg(clock=stamp))
        self.publish_parsed(parsed, stamp)

    def publish_parsed(self, parsed: Parsed, stamp) -> None:
        if parsed.fault is not None:
            self.faults.drop(parsed.fault_topic, parsed.fault)
        for reading in parsed.readings:
            publisher, build = self.publishers_by_reading[type(reading)]
            publisher.publish(build(reading, stamp, self.messages))

    def _watch_silence(self, now_s: float, read: bool) -> None:
        """A source without a line for ``silence_timeout_s`` is counted once, until lines come again."""
        if read:
            if self.silent:
                self.get_logger().info(f"{self.source.describe()}: lines again after {now_s - self._last_line_s:.1f} s")
            self.silent, self._last_line_s = False, now_s
        elif not self.silent and now_s - self._last_line_s >= self.settings.silence_timeout_s \
                and not (self._replays and self.source.finished):
            self.silent = True
            self.faults.count(LINE_TOPIC, "source silent", f"no line from {self.source.describe()} for "
                                                           f"{self.settings.silence_timeout_s:g} s")

    def _report_source(self) -> None:
        error = self.source.error
        if error is not None and error != self._reported_error:
            self.get_logger().error(f"{self.source.describe()}: {error} (retrying)")
        self._reported_error = error
        if self._replays and self.source.finished and not self.timer.is_canceled():
            self.timer.cancel()
            self._done_pub.publish(UInt64(data=self.source.lines_read))
            self.get_logger().info(f"replay of {self.source.path} done: {self.source.lines_read} lines")

    def destroy_node(self) -> None:
        if self.source is not None:
            self.source.close()
        super().destroy_node()


def main(args=None):
    sys.exit(run(NmeaNode, args))


if __name__ == "__main__":
    main()
