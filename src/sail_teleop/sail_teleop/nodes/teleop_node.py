"""teleop_node (node ``sail_teleop``): key events on ``/keyboard/key`` to the teacher boat's stamped ``cmd_vel``, and
the teacher's takeover of a robot.

At the world's frame rate it publishes geometry_msgs/TwistStamped stamped with the newest
``/clock`` it has received, ``angular.z`` = plus or minus the world's turn rate while a turn key
is held (``sail_teleop.core.KeyState``), 0 otherwise; with ``wait_for_first_key`` nothing before the first
turn or stop key; and a zero command when it shuts down. The selection keys (``sail_teleop.core.steering``)
give the keys to a robot of ``takeover_boats``: for every ``/clock`` it publishes one ``<robot>/takeover``
record per robot (``sail_common.records.TAKEOVER``, stamped with that clock), in control with the held keys'
yaw rate for the selected one. Parameters and timing are described in the package README.
"""

from __future__ import annotations

from dataclasses import dataclass
import json
import sys

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import InvalidParameterValueException
from rosgraph_msgs.msg import Clock
from sail_common.description import WorldListener
from sail_common.faults import FaultCounter
from sail_common.params import ParamSpec, declare
from sail_common.qos import COMMAND, LATCHED, SENSOR
from sail_common.records import TAKEOVER
from sail_common.runtime import LastCommandNode, run
from sail_common.wire_out import RecordTemplate
from sail_common.world import WorldDescription, WorldMismatch
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String

from sail_teleop.core.keys import HOLD_TIMEOUT_S, REPEAT_TIMEOUT_S, KeyBindings, KeyState
from sail_teleop.core.steering import MAX_ROBOTS, Steering

KEY_TOPIC = "keyboard/key"  # relative: /keyboard/key unless a namespace applies
CLOCK_TOPIC = "/clock"
STEERING_TOPIC = "~/steering"
MAX_KEY_NAME = 32

SPECS = [
    ParamSpec("cmd_vel_topic", "/teacher/cmd_vel", "where the commands go", read_only=True),
    ParamSpec("hold_timeout_s", HOLD_TIMEOUT_S, "a key counts as held this long after its first press (bridges the "
              "keyboard's repeat delay)", low=0.0, high=5.0),
    ParamSpec("repeat_timeout_s", REPEAT_TIMEOUT_S, "a key counts as held this long after an auto-repeat",
              low=0.0, high=5.0),
    ParamSpec("left_keys", ["left"], "key names that turn left (counter-clockwise)"),
    ParamSpec("right_keys", ["right"], "key names that turn right (clockwise)"),
    ParamSpec("stop_keys", ["space", "down"], "key names that end a turn at once"),
    ParamSpec("frame_id", "teacher/base_link", "header.frame_id of the commands", read_only=True),
    ParamSpec("wait_for_first_key", True, "publish no command before the first turn or stop key (the teacher boat "
              "waits for the person at the keys)", read_only=True),
    ParamSpec("takeover_boats", [], f"robots the keys can take over (keys 1..{MAX_ROBOTS} in this order, 0 or t "
              "back to the teacher's own boat): one <robot>/takeover record each per /clock; [] = none",
              read_only=True),
]
LIVE = ("hold_timeout_s", "repeat_timeout_s", "left_keys", "right_keys", "stop_keys")


@dataclass(frozen=True)
class TeleopSettings:
    cmd_vel_topic: str
    frame_id: str
    wait_for_first_key: bool
    takeover_boats: list


def key_bindings(values: dict, steering: Steering) -> KeyBindings:
    """The bindings of parameter values (raises ValueError for a key bound twice, or a selection key bound)."""
    bindings = KeyBindings(tuple(values["left_keys"]), tuple(values["right_keys"]), tuple(values["stop_keys"]))
    taken = sorted(k for k in (*bindings.left_keys, *bindings.right_keys, *bindings.stop_keys) if steering.selects(k))
    if taken:
        raise ValueError(f"keys {taken} select the boat the keys steer ({', '.join(steering.keys)}); bind others")
    return bindings


class TeleopNode(LastCommandNode):
    def __init__(self, **kwargs):
        super().__init__("sail_teleop", **kwargs)
        s = self.settings = declare(self, SPECS, TeleopSettings)
        try:
            self.steering = Steering(s.takeover_boats, s.wait_for_first_key)
        except ValueError as exc:
            raise InvalidParameterValueException("takeover_boats", s.takeover_boats, str(exc)) from exc
        values = self._live_values()
        try:
            key_bindings(values, self.steering)
        except ValueError as exc:
            raise InvalidParameterValueException("left_keys/right_keys/stop_keys", values, str(exc)) from exc
        self.faults = FaultCounter(self)
        self.keys: KeyState | None = None
        self.newest_frame: Time | None = None  # the stamp of the newest /clock: the sim's newest frame
        self._steering_publisher = self.create_publisher(String, STEERING_TOPIC, LATCHED)
        self._publish_steering()
        self.add_on_set_parameters_callback(self._check_bindings)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.world = WorldListener(self, self._on_world, self.faults)

    def _on_world(self, world: WorldDescription) -> None:
        robots = self.steering.robots
        if not set(robots) <= set(world.boats):
            raise WorldMismatch(f"takeover_boats: the world has boats {list(world.boats)}, teleop_node takes over "
                                f"{list(robots)}")
        self.turn_rate_radps = world.turn_rate_radps
        self.keys = self._key_state()
        # Reliable: heard by the agent's subscription in either stepping mode.
        self.takeover_publishers = [self.create_publisher(PointCloud2, f"{r}/takeover", COMMAND) for r in robots]
        self._record = RecordTemplate(TAKEOVER.message(np.zeros(TAKEOVER.size), Time()))
        self.publisher = self.create_publisher(TwistStamped, self.settings.cmd_vel_topic, COMMAND)
        self.create_subscription(String, KEY_TOPIC, self._on_key, COMMAND)
        self.create_subscription(Clock, CLOCK_TOPIC, self._on_clock, SENSOR)  # best effort hears either QoS
        self.timer = self.create_timer(world.dt_s, self._publish_command)
        waits = ", after the first turn or stop key" if not self.steering.started else ""
        takeover = (f"; keys 1..{len(robots)} take over {list(robots)}, 0 or t back" if robots else "")
        self.get_logger().info(
            f"commands on {self.publisher.topic_name} at {world.frame_rate_hz} Hz{waits}, turn rate "
            f"{world.turn_rate_radps:.4f} rad/s{takeover}")

    def _key_state(self) -> KeyState:
        values = self._live_values()
        return KeyState(self.turn_rate_radps, values["hold_timeout_s"], values["repeat_timeout_s"],
                        key_bindings(values, self.steering))

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_clock(self, msg: Clock) -> None:
        """A new frame: the robots' takeover records of it, stamped with it."""
        self.newest_frame = msg.clock
        if self.takeover_publishers:
            values = self.steering.takeover_values(self.keys.command(self._now_s()))
            for publisher, record in zip(self.takeover_publishers, values, strict=True):
                publisher.publish(self._record.bytes_of(msg.clock, np.array(record)))

    def _on_key(self, msg: String) -> None:
        key = msg.data
        if not key:
            self.faults.drop(KEY_TOPIC, "empty key name")
        elif len(key) > MAX_KEY_NAME:
            self.faults.drop(KEY_TOPIC, f"key name longer than {MAX_KEY_NAME} characters")
        elif self.steering.selects(key):
            if self.steering.select(key):
                self.keys.release()  # a turn held for one boat does not carry over to the next
                self._publish_steering()
        elif self.keys.press(key, self._now_s()) and self.steering.start():
            self._publish_steering()

    def _publish_steering(self) -> None:
        self._steering_publisher.publish(String(data=json.dumps(self.steering.status())))
        steered = self.steering.selected or "the teacher's own boat"
        self.get_logger().info(f"the keys steer {steered}" + ("" if self.steering.started else
                                                              " (waiting for the first turn or stop key)"))

    def _publish_command(self) -> None:
        # No /clock heard yet: nothing to answer, unless the teacher's first key came; then the answer is frame 0's
        # (stamp 0), the frame a world held for the teacher's first command waits at, its /clock perhaps sent
        # before this node listened (a sim past frame 0 drops it as late, and the next /clock comes at once).
        if self.newest_frame is None and not (self.settings.wait_for_first_key and self.steering.started):
            return
        yaw_rate = self.steering.teacher_yaw_rate(self.keys.command(self._now_s()))
        if yaw_rate is not None:
            self.publish_yaw_rate(yaw_rate)

    def publish_yaw_rate(self, yaw_rate_radps: float) -> None:
        self.publisher.publish(self.command(yaw_rate_radps))

    def command(self, yaw_rate_radps: float) -> TwistStamped:
        """A command stamped with the newest frame heard (stamp 0 before the first)."""
        msg = TwistStamped()
        msg.header.stamp = self.newest_frame if self.newest_frame is not None else Time()
        msg.header.frame_id = self.settings.frame_id
        msg.twist.angular.z = float(yaw_rate_radps)
        return msg

    def _live_values(self, overrides=()) -> dict:
        values = {name: self.get_parameter(name).value for name in LIVE}
        values.update({p.name: p.value for p in overrides if p.name in LIVE})
        for name in ("left_keys", "right_keys", "stop_keys"):
            values[name] = list(values[name])
        return values

    def _check_bindings(self, params) -> SetParametersResult:
        try:
            key_bindings(self._live_values(params), self.steering)
        except (ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params) -> None:
        if self.keys is not None and any(p.name in LIVE for p in params):
            self.keys = self._key_state()

    def last_command(self) -> TwistStamped:
        """Straight on: the turn stopped."""
        return self.command(0.0)

    def on_shutdown(self) -> None:
        if not self.steering.started:  # it never commanded the boat: nothing to stop, and no start to give
            if self.timer is not None:
                self.timer.cancel()
            self._stopped = True
            return
        super().on_shutdown()


def main(args=None):
    sys.exit(run(TeleopNode, args))


if __name__ == "__main__":
    main()
