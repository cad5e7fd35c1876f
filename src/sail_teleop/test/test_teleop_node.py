"""teleop_node through an executor: keys in, Twist at the frame rate out, zero after the hold, zero on shutdown."""

from __future__ import annotations

import json
import math
import os
import signal
import sys

from geometry_msgs.msg import Twist, TwistStamped
import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_common.qos import COMMAND, LATCHED
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from sail_teleop.nodes.teleop_node import DEFAULT_TURN_RATE_RADPS, KEY_TOPIC, TeleopNode
from std_msgs.msg import String

RATE = DEFAULT_TURN_RATE_RADPS
NS = f"/teleop_test_{os.getpid()}"  # a namespace of this test run's own: no other graph can cross-talk
CMD = "teacher/cmd_vel"  # relative, inside NS
BASE = [Parameter("cmd_vel_topic", value=CMD)]


def yaw(msg) -> float:
    return (msg.twist if isinstance(msg, TwistStamped) else msg).angular.z


class Rig:
    """A teleop node and a test node (key publisher, command collector) in one executor."""

    def __init__(self, ros_context, executor, overrides=(), msg_type=Twist):
        self.executor = executor
        self.teleop = TeleopNode(context=ros_context, parameter_overrides=BASE + list(overrides), namespace=NS)
        self.probe = Node("teleop_probe", context=ros_context, namespace=NS)
        executor.add_node(self.teleop)
        executor.add_node(self.probe)
        self.keys = self.probe.create_publisher(String, KEY_TOPIC, COMMAND)
        self.commands = MessageCollector(self.probe, msg_type, CMD, COMMAND)
        wait_for_count(executor, self.keys.get_subscription_count, 1, what="teleop key subscription")
        self.commands.wait(executor, 1)  # the timer runs: commands flow before any key

    def press(self, key: str) -> None:
        self.keys.publish(String(data=key))

    def wait_yaw(self, value: float, timeout_s: float = 10.0) -> int:
        """Spin until a command with ``value`` arrives after the ones seen so far; return its index."""
        start = len(self.commands.messages)

        def arrived():
            return any(math.isclose(yaw(m), value, abs_tol=1e-12) for m in self.commands.messages[start:])

        spin_until(self.executor, arrived, timeout_s, f"a command of {value} rad/s")
        return next(i for i in range(start, len(self.commands.messages))
                    if math.isclose(yaw(self.commands.messages[i]), value, abs_tol=1e-12))


def test_defaults_and_frame_rate(ros_context, executor):
    plain = TeleopNode(context=ros_context, namespace=NS)
    assert plain.publisher.topic_name == "/teacher/cmd_vel"  # absolute by default: the teacher boat's
    plain.destroy_node()
    rig = Rig(ros_context, executor)
    assert rig.teleop.timer.timer_period_ns == 25_000_000  # 40 fps
    assert rig.teleop.config.turn_rate_radps == pytest.approx(math.radians(40.0))
    assert all(yaw(m) == 0.0 for m in rig.commands.messages)  # no key: zero


def test_key_held_full_turn_then_zero_after_the_hold_timeout(ros_context, executor):
    rig = Rig(ros_context, executor, [Parameter("hold_timeout_s", value=0.3)])
    rig.press("left")
    first = rig.wait_yaw(RATE)
    last = rig.wait_yaw(0.0)
    held = [yaw(m) for m in rig.commands.messages[first:last]]
    assert len(held) >= 2 and set(held) == {RATE}  # full left, every frame of the hold
    rig.press("right")
    first = rig.wait_yaw(-RATE)
    last = rig.wait_yaw(0.0)
    assert {yaw(m) for m in rig.commands.messages[first:last]} == {-RATE}


def test_auto_repeat_keeps_turning_and_stop_key_stops(ros_context, executor):
    rig = Rig(ros_context, executor, [Parameter("hold_timeout_s", value=0.5),
                                      Parameter("repeat_timeout_s", value=0.5)])
    rig.press("right")
    first = rig.wait_yaw(-RATE)
    for _ in range(20):  # auto-repeat, well inside the repeat timeout
        rig.press("right")
        executor.spin_once(timeout_sec=0.02)
    assert {yaw(m) for m in rig.commands.messages[first:]} == {-RATE}
    rig.press("space")
    rig.wait_yaw(0.0)


def test_bindings_and_turn_rate_are_parameters_and_change_live(ros_context, executor):
    rig = Rig(ros_context, executor, [Parameter("left_keys", value=["a"]), Parameter("turn_rate_radps", value=0.5),
                                      Parameter("hold_timeout_s", value=0.3)])
    rig.press("a")
    rig.wait_yaw(0.5)
    rig.wait_yaw(0.0)
    result = rig.teleop.set_parameters([Parameter("right_keys", value=["a"])])[0]
    assert not result.successful and "bound twice" in result.reason
    assert rig.teleop.set_parameters([Parameter("right_keys", value=["d"])])[0].successful
    rig.press("d")
    rig.wait_yaw(-0.5)


def test_bad_values_refused_at_start(ros_context):
    with pytest.raises(InvalidParameterValueException, match="bound twice"):
        TeleopNode(context=ros_context, parameter_overrides=[Parameter("stop_keys", value=["left"])], namespace=NS)
    with pytest.raises(InvalidParameterValueException):
        TeleopNode(context=ros_context, parameter_overrides=[Parameter("hold_timeout_s", value=-1.0)], namespace=NS)


def test_malformed_keys_are_counted_not_fatal(ros_context, executor):
    rig = Rig(ros_context, executor)
    faults = MessageCollector(rig.probe, String, f"{NS}/sail_teleop/input_faults", LATCHED)
    rig.press("")
    rig.press("k" * 100)
    spin_until(executor, lambda: faults.messages and sum(json.loads(faults.messages[-1].data).values()) == 2,
               10.0, "two counted faults")
    rig.press("left")
    rig.wait_yaw(RATE)


def test_stamped_option(ros_context, executor):
    rig = Rig(ros_context, executor, [Parameter("stamped", value=True)], msg_type=TwistStamped)
    rig.press("left")
    rig.wait_yaw(RATE)
    msgs = rig.commands.messages
    assert msgs[-1].header.frame_id == "teacher/base_link"
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs]
    assert stamps == sorted(stamps) and stamps[-1] > 0


def test_zero_on_shutdown_in_process(ros_context, executor):
    rig = Rig(ros_context, executor, [Parameter("hold_timeout_s", value=5.0)])
    rig.press("left")
    rig.wait_yaw(RATE)
    executor.remove_node(rig.teleop)
    rig.teleop.destroy_node()  # what the graph runner does: destroy sends the zero too
    spin_until(executor, lambda: yaw(rig.commands.messages[-1]) == 0.0, 10.0, "the zero command")


def test_zero_on_sigint_of_the_executable(ros_context, executor, launch):
    probe = Node("teleop_probe", context=ros_context, namespace=NS)
    executor.add_node(probe)
    keys = probe.create_publisher(String, KEY_TOPIC, COMMAND)
    commands = MessageCollector(probe, Twist, CMD, COMMAND)
    proc = launch.start([sys.executable, "-m", "sail_teleop.nodes.teleop_node", "--ros-args", "-r", f"__ns:={NS}",
                         "-p", f"cmd_vel_topic:={CMD}", "-p", "hold_timeout_s:=5.0"], name="teleop_node")
    wait_for_count(executor, keys.get_subscription_count, 1, 30.0, "teleop key subscription")
    commands.wait(executor, 1, timeout_s=30.0)

    def turning() -> bool:
        keys.publish(String(data="left"))
        executor.spin_once(timeout_sec=0.05)
        return bool(commands.messages) and yaw(commands.messages[-1]) == RATE

    spin_until(executor, turning, 10.0, "a full left turn")
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=15) == 0, launch.log(proc)
    spin_until(executor, lambda: yaw(commands.messages[-1]) == 0.0, 10.0, "the zero command on shutdown")
