"""web_console_node (node ``sail_web_console``): the teacher's console as a local web page.

It serves the page (``sail_teleop.core.console_server``) from a thread of its own, feeds what the
page shows (``sail_teleop.core.ConsoleState``) from the world description, each boat's ``odom`` and
``event``, ``sail_agent/phase``, ``sail_agent/progress``, ``sail_agent/summed_reward`` and teleop_node's
``sail_teleop/steering``, and publishes the keys pressed in the page on ``/keyboard/key`` as
``keyboard_node`` does. It logs each phase change, the robots' release and each round once. Its URL is
logged and published latched on ``~/url``. Topics and parameters are described in the package README.
"""

from __future__ import annotations

from dataclasses import dataclass
import sys
import threading

from nav_msgs.msg import Odometry
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from sail_common.clock import frame_of, stamp_ns
from sail_common.description import WorldListener
from sail_common.faults import FaultCounter
from sail_common.messages import pose_fault, yaw_of_quaternion
from sail_common.params import ParamSpec, declare
from sail_common.qos import COMMAND, LATCHED, SENSOR
from sail_common.runtime import run
from sail_common.world import WorldDescription
from std_msgs.msg import Float64MultiArray, String

from sail_teleop.core.console import TRACK_POINTS, ConsoleState
from sail_teleop.core.console_server import ConsoleServer
from sail_teleop.core.progress import parse_progress
from sail_teleop.core.steering import parse_steering

KEY_TOPIC = "keyboard/key"  # relative: /keyboard/key unless a namespace applies, as keyboard_node's
PHASE_TOPIC = "sail_agent/phase"
PROGRESS_TOPIC = "sail_agent/progress"
SUMMED_REWARD_TOPIC = "sail_agent/summed_reward"
STEERING_TOPIC = "sail_teleop/steering"  # teleop_node's ~/steering

SPECS = [
    ParamSpec("host", "127.0.0.1", "the address the page is served on (a loopback address keeps it on this "
              "machine)", read_only=True),
    ParamSpec("port", 8765, "the TCP port of the page; 0 = any free port (the URL is logged and on ~/url)",
              low=0, high=65535, read_only=True),
    ParamSpec("teacher_boat", "teacher", "the boat the keys steer (highlighted, its target shown)", read_only=True),
    ParamSpec("update_rate_hz", 10.0, "updates a second sent to each open page", low=1.0, high=60.0,
              read_only=True),
    ParamSpec("repeat_interval_s", 0.05, "how often the page sends a held key again (teleop_node holds a turn "
              "for repeat_timeout_s after each)", low=0.01, high=0.5, read_only=True),
    ParamSpec("track_points", TRACK_POINTS, "track points kept per boat", low=10, high=100_000, read_only=True),
]


@dataclass(frozen=True)
class ConsoleSettings:
    host: str
    port: int
    teacher_boat: str
    update_rate_hz: float
    repeat_interval_s: float
    track_points: int


class WebConsoleNode(Node):
    def __init__(self, **kwargs):
        self.server: ConsoleServer | None = None
        self._key_lock = threading.Lock()  # keys come from server threads; destroy_node waits for one in flight
        self._closed = False
        super().__init__("sail_web_console", **kwargs)
        s = self.settings = declare(self, SPECS, ConsoleSettings)
        self.faults = FaultCounter(self)
        self.state = ConsoleState(s.teacher_boat, s.track_points, repeat_interval_s=s.repeat_interval_s)
        self.key_publisher = self.create_publisher(String, KEY_TOPIC, COMMAND)
        self.create_subscription(String, PHASE_TOPIC, self._on_phase, LATCHED)
        self.create_subscription(String, PROGRESS_TOPIC, self._on_progress, LATCHED)
        self.create_subscription(String, STEERING_TOPIC, self._on_steering, LATCHED)
        self.create_subscription(Float64MultiArray, SUMMED_REWARD_TOPIC, self._on_summed_reward, LATCHED)
        self.world = WorldListener(self, self._on_world, self.faults, on_restart=self.state.restart)
        try:
            self.server = ConsoleServer(self.state, self._publish_key, s.host, s.port, s.update_rate_hz)
        except OSError as exc:
            raise InvalidParameterValueException("port", s.port, f"cannot serve on {s.host}:{s.port}: {exc}; "
                                                 "choose another port (0 = any free port)") from exc
        self.url = self.server.url
        self.server.start()
        self._url_publisher = self.create_publisher(String, "~/url", LATCHED)
        self._url_publisher.publish(String(data=self.url))
        self.get_logger().info(f"teacher's console at {self.url} (keys on {self.key_publisher.topic_name})")

    def _on_world(self, world: WorldDescription) -> None:
        self.frame_rate_hz = world.frame_rate_hz
        self.state.set_world(world)
        for boat in world.boats:  # best effort hears the sim in either stepping mode
            self.create_subscription(Odometry, f"{boat}/odom", lambda m, b=boat: self._on_odom(b, m), SENSOR)
            self.create_subscription(String, f"{boat}/event", lambda m, b=boat: self._on_event(b, m), SENSOR)

    def _on_odom(self, boat: str, msg: Odometry) -> None:
        fault = pose_fault(msg.pose.pose)
        if fault is not None:
            self.faults.drop(f"{boat}/odom", fault)
            return
        p = msg.pose.pose.position
        v = msg.twist.twist.linear
        frame = frame_of(stamp_ns(msg.header.stamp), self.frame_rate_hz)
        self.state.on_odom(boat, (p.x, p.y, yaw_of_quaternion(msg.pose.pose.orientation)), (v.x, v.y),
                           msg.twist.twist.angular.z, frame)

    def _on_event(self, boat: str, msg: String) -> None:
        self.state.on_event(boat, msg.data)
        self._log_news()

    def _on_phase(self, msg: String) -> None:
        self.state.on_phase(msg.data)
        self._log_news()

    def _on_progress(self, msg: String) -> None:
        try:
            progress = parse_progress(msg.data)
        except ValueError as exc:
            self._drop(PROGRESS_TOPIC, "not the agent's progress JSON", exc)
            return
        self.state.on_progress(progress)
        self._log_news()

    def _on_steering(self, msg: String) -> None:
        try:
            self.state.on_steering(parse_steering(msg.data))
        except ValueError as exc:
            self._drop(STEERING_TOPIC, "not teleop_node's steering JSON", exc)

    def _drop(self, topic: str, fault: str, reason: Exception) -> None:
        self.get_logger().warning(f"{topic}: {reason}", throttle_duration_sec=2.0)
        self.faults.drop(topic, fault)

    def _log_news(self) -> None:
        for line in self.state.take_news():
            self.get_logger().info(line)

    def _on_summed_reward(self, msg: Float64MultiArray) -> None:
        if len(msg.data) != 2:
            self.faults.drop(SUMMED_REWARD_TOPIC, "not [step, summed reward]")
            return
        self.state.on_summed_reward(float(msg.data[0]), float(msg.data[1]))

    def _publish_key(self, name: str) -> None:
        with self._key_lock:
            if self._closed:
                return
            self.key_publisher.publish(String(data=name))
        self.state.on_key(name)

    def destroy_node(self) -> None:
        if self.server is not None:
            self.server.stop()  # ends every page's stream
        with self._key_lock:
            self._closed = True
        super().destroy_node()


def main(args=None):
    sys.exit(run(WebConsoleNode, args))


if __name__ == "__main__":
    main()
