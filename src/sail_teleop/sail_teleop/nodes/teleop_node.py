"""teleop_node (node ``sail_teleop``): key events on ``/keyboard/key`` to the teacher boat's ``cmd_vel``.

On a timer at ``frame_rate_hz`` it publishes geometry_msgs/Twist (or, with
``stamped``, TwistStamped, Jazzy's direction for ``cmd_vel``) on ``cmd_vel_topic``:
``angular.z = +turn_rate_radps`` (full left) or ``-turn_rate_radps`` (full right)
while a turn key is held, 0 otherwise; the hold logic is ``sail_teleop.core.KeyState``.
It publishes a zero command when it shuts down. The timer follows the node's clock:
wall time unless ``use_sim_time`` is set, which is right for a human in realtime mode.
Turn rate, timeouts and key bindings can be changed while it runs.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import sys

from geometry_msgs.msg import Twist, TwistStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from sail_common.faults import FaultCounter
from sail_common.params import ParamSpec, declare
from sail_common.qos import COMMAND
from sail_common.runtime import run
from std_msgs.msg import String

from sail_teleop.core import KeyBindings, KeyState

KEY_TOPIC = "keyboard/key"  # relative: /keyboard/key unless a namespace applies
MAX_KEY_NAME = 32
SHUTDOWN_ACK_TIMEOUT_S = 1.0
DEFAULT_TURN_RATE_RADPS = math.radians(1.0) * 40.0  # the sim's maximum: 1 deg per frame at 40 fps

SPECS = [
    ParamSpec("cmd_vel_topic", "/teacher/cmd_vel", "where the commands go", read_only=True),
    ParamSpec("frame_rate_hz", 40.0, "command publishing rate (the sim's frame rate)", low=1.0, high=1000.0,
              read_only=True),
    ParamSpec("turn_rate_radps", DEFAULT_TURN_RATE_RADPS, "yaw rate of a full turn, rad/s", low=0.0, high=2 * math.pi),
    ParamSpec("hold_timeout_s", 0.7, "a key counts as held this long after its first press (bridges the "
              "keyboard's repeat delay)", low=0.0, high=5.0),
    ParamSpec("repeat_timeout_s", 0.15, "a key counts as held this long after an auto-repeat", low=0.0, high=5.0),
    ParamSpec("left_keys", ["left"], "key names that turn left (counter-clockwise)"),
    ParamSpec("right_keys", ["right"], "key names that turn right (clockwise)"),
    ParamSpec("stop_keys", ["space", "down"], "key names that end a turn at once"),
    ParamSpec("stamped", False, "publish geometry_msgs/TwistStamped instead of Twist", read_only=True),
    ParamSpec("frame_id", "teacher/base_link", "header.frame_id of TwistStamped commands", read_only=True),
]
LIVE = ("turn_rate_radps", "hold_timeout_s", "repeat_timeout_s", "left_keys", "right_keys", "stop_keys")


@dataclass(frozen=True)
class TeleopConfig:
    cmd_vel_topic: str
    frame_rate_hz: float
    turn_rate_radps: float
    hold_timeout_s: float
    repeat_timeout_s: float
    left_keys: list
    right_keys: list
    stop_keys: list
    stamped: bool
    frame_id: str


def key_state(values: dict) -> KeyState:
    """A fresh KeyState from parameter values (raises ValueError for a key bound twice)."""
    bindings = KeyBindings(tuple(values["left_keys"]), tuple(values["right_keys"]), tuple(values["stop_keys"]))
    return KeyState(values["turn_rate_radps"], values["hold_timeout_s"], values["repeat_timeout_s"], bindings)


class TeleopNode(Node):
    def __init__(self, **kwargs):
        super().__init__("sail_teleop", **kwargs)
        self.config = declare(self, SPECS, TeleopConfig)
        values = {name: getattr(self.config, name) for name in LIVE}
        try:
            self.keys = key_state(values)
        except ValueError as exc:
            raise InvalidParameterValueException("left_keys/right_keys/stop_keys", values, str(exc)) from exc
        self.faults = FaultCounter(self)
        self._message_type = TwistStamped if self.config.stamped else Twist
        self.publisher = self.create_publisher(self._message_type, self.config.cmd_vel_topic, COMMAND)
        self.create_subscription(String, KEY_TOPIC, self._on_key, COMMAND)
        self.timer = self.create_timer(1.0 / self.config.frame_rate_hz, self._publish_command)
        self.add_on_set_parameters_callback(self._check_bindings)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._stopped = False

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_key(self, msg: String) -> None:
        key = msg.data
        if not key:
            self.faults.drop(KEY_TOPIC, "empty key name")
        elif len(key) > MAX_KEY_NAME:
            self.faults.drop(KEY_TOPIC, f"key name longer than {MAX_KEY_NAME} characters")
        else:
            self.keys.press(key, self._now_s())

    def _publish_command(self) -> None:
        self.publish_yaw_rate(self.keys.command(self._now_s()))

    def publish_yaw_rate(self, yaw_rate_radps: float) -> None:
        msg = self._message_type()
        twist = msg.twist if self.config.stamped else msg
        twist.angular.z = float(yaw_rate_radps)
        if self.config.stamped:
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = self.config.frame_id
        self.publisher.publish(msg)

    def _live_values(self, overrides=()) -> dict:
        values = {name: self.get_parameter(name).value for name in LIVE}
        values.update({p.name: p.value for p in overrides if p.name in LIVE})
        for name in ("left_keys", "right_keys", "stop_keys"):
            values[name] = list(values[name])
        return values

    def _check_bindings(self, params) -> SetParametersResult:
        try:
            key_state(self._live_values(params))
        except (ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params) -> None:
        if any(p.name in LIVE for p in params):
            self.keys = key_state(self._live_values())

    def on_shutdown(self) -> None:
        """Stop the turn: one zero command, while the context is still valid, and wait (briefly) until
        the subscribers have it: the process may end right after, taking unsent samples with it."""
        if not self._stopped:
            self._stopped = True
            self.timer.cancel()
            self.publish_yaw_rate(0.0)
            self.publisher.wait_for_all_acked(Duration(seconds=SHUTDOWN_ACK_TIMEOUT_S))

    def destroy_node(self) -> None:
        if self.context.ok():
            self.on_shutdown()
        super().destroy_node()


def main(args=None):
    sys.exit(run(TeleopNode, args))


if __name__ == "__main__":
    main()
