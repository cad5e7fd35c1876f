"""rudder_node through an executor: cmd_vel to rudder/command (open and closed loop, the limit), the failsafe
centring when commands stop, open loop when measurements stop, faults counted, gains live, centred on shutdown
and on SIGINT of the executable."""

from __future__ import annotations

import json
import math
import os
import signal
import sys

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_boat.nodes.rudder_node import RudderNode
from sail_common.messages import set_yaw
from sail_common.qos import COMMAND, LATCHED, LOCKSTEP
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64, String

NS = f"/rudder_test_{os.getpid()}"
FAST = [Parameter("rate_hz", value=100.0)]


class Helm:
    """Commands yaw rates, reports measured ones, collects the rudder's angles."""

    def __init__(self, ros_context, executor):
        self.executor = executor
        self.node = Node("rudder_helm", context=ros_context, namespace=NS)
        executor.add_node(self.node)
        self.cmd = self.node.create_publisher(TwistStamped, "cmd_vel", COMMAND)
        self.odom = self.node.create_publisher(Odometry, "odom", LOCKSTEP)
        self.heading = self.node.create_publisher(Imu, "heading", LOCKSTEP)
        self.angles = MessageCollector(self.node, Float64, "rudder/command", COMMAND)
        self.faults = MessageCollector(self.node, String, f"{NS}/sail_rudder/input_faults", LATCHED)

    def command(self, yaw_rate: float) -> None:
        msg = TwistStamped()
        msg.twist.angular.z = yaw_rate
        self.cmd.publish(msg)

    def measure(self, yaw_rate: float) -> None:
        msg = Odometry()
        msg.twist.twist.angular.z = yaw_rate
        self.odom.publish(msg)

    def angle(self) -> float:
        return self.angles.messages[-1].data

    def hold(self, predicate, what: str, command: float | None = None, measured: float | None = None,
             timeout_s: float = 10.0) -> None:
        """Spin, commanding and measuring as given each time round, until ``predicate()`` holds."""
        def ready() -> bool:
            if command is not None:
                self.command(command)
            if measured is not None:
                self.measure(measured)
            return bool(self.angles.messages) and predicate()

        spin_until(self.executor, ready, timeout_s, what)


def rig(ros_context, executor, overrides=()):
    helm = Helm(ros_context, executor)
    node = RudderNode(context=ros_context, namespace=NS, parameter_overrides=FAST + list(overrides))
    executor.add_node(node)
    wait_for_count(executor, helm.cmd.get_subscription_count, 1, what="the rudder's cmd_vel subscription")
    helm.angles.wait(executor, 1)
    return helm, node


def test_centred_without_commands_and_a_port_turn_is_a_negative_angle(ros_context, executor):
    helm, node = rig(ros_context, executor)
    assert helm.angle() == 0.0 and node.mode == "centred"
    helm.hold(lambda: helm.angle() == pytest.approx(-0.2), "the feedforward's -0.2 rad", command=0.2)
    assert node.mode == "open loop"  # no measurement: feedforward alone


def test_closed_loop_a_yaw_rate_short_of_the_command_puts_on_more_rudder_up_to_the_limit(ros_context, executor):
    helm, node = rig(ros_context, executor)
    limit = node.controller.config.max_angle_rad
    helm.hold(lambda: helm.angle() == pytest.approx(-limit), "the rudder hard over", command=0.3, measured=0.0)
    assert node.mode == "closed loop"
    assert min(m.data for m in helm.angles.messages) >= -limit - 1e-12
    steps = [abs(b.data - a.data) for a, b in zip(helm.angles.messages, helm.angles.messages[1:], strict=False)]
    assert max(steps) <= node.controller.config.max_rate_radps * 0.2  # slewed, never jumped (0.2 s: any tick)
    helm.hold(lambda: helm.angle() > -0.25, "less rudder once the boat turns faster than commanded",
              command=0.3, measured=0.6)


def test_the_failsafe_centres_the_rudder_when_commands_stop(ros_context, executor):
    helm, node = rig(ros_context, executor, [Parameter("command_timeout_s", value=0.3)])
    helm.hold(lambda: helm.angle() == pytest.approx(-0.25), "turning", command=0.25)
    seen = len(helm.angles.messages)
    spin_until(executor, lambda: helm.angle() == 0.0, 10.0, "the rudder centred after the timeout")
    assert node.mode == "centred"
    assert all(m.data <= 0.0 for m in helm.angles.messages[seen:])  # back to the centre, not past it
    helm.hold(lambda: helm.angle() == pytest.approx(0.1), "steering again", command=-0.1)


def test_a_measurement_that_stops_leaves_the_feedforward_alone_steering(ros_context, executor):
    helm, node = rig(ros_context, executor, [Parameter("measurement_timeout_s", value=0.3)])
    helm.hold(lambda: node.mode == "closed loop" and helm.angle() == pytest.approx(-0.2, abs=1e-3),
              "closed loop on a yaw rate that meets the command", command=0.2, measured=0.2)
    helm.hold(lambda: node.mode == "open loop", "open loop once the measurements stop", command=0.2)
    helm.hold(lambda: helm.angle() == pytest.approx(-0.2), "the feedforward's angle, the integral cleared",
              command=0.2)
    helm.hold(lambda: node.mode == "closed loop", "closed loop again with a measurement", command=0.2, measured=0.2)


def test_bad_input_is_counted_and_gains_change_live(ros_context, executor):
    helm, node = rig(ros_context, executor)
    helm.command(math.nan)
    helm.measure(math.inf)
    expected = {"cmd_vel:non-finite angular.z": 1, "odom:non-finite twist.angular.z": 1}
    spin_until(executor, lambda: helm.faults.messages and json.loads(helm.faults.messages[-1].data) == expected,
               10.0, f"the fault counts {expected}")
    assert node.mode == "centred"  # the NaN was no command
    assert node.set_parameters([Parameter("kff_rad_per_radps", value=2.0)])[0].successful
    helm.hold(lambda: helm.angle() == pytest.approx(-0.2), "the new feedforward", command=0.1)
    assert not node.set_parameters([Parameter("kp_rad_per_radps", value=-1.0)])[0].successful


def test_the_heading_as_the_measurement(ros_context, executor):
    helm, node = rig(ros_context, executor, [Parameter("measured_yaw_rate", value="heading")])
    wait_for_count(executor, helm.heading.get_subscription_count, 1, what="the rudder's heading subscription")
    stamp = [0.0]

    def turning_heading() -> bool:  # a heading turning at 0.2 rad/s on its stamps
        stamp[0] += 0.05
        msg = Imu()
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp[0]), int(round(stamp[0] % 1.0 * 1e9))
        set_yaw(msg.orientation, 0.2 * stamp[0])
        msg.angular_velocity_covariance[0] = -1.0
        helm.heading.publish(msg)
        return node.mode == "closed loop" and helm.angle() == pytest.approx(-0.2, abs=0.01)

    helm.hold(turning_heading, "closed loop on the heading's yaw rate, which meets the command", command=0.2)


def test_bad_parameters_are_refused_at_start(ros_context):
    for name, value in (("max_angle_rad", 2.0), ("ki_rad_per_rad", -0.1), ("measured_yaw_rate", "gyro")):
        with pytest.raises(InvalidParameterValueException):
            RudderNode(context=ros_context, namespace=NS, parameter_overrides=[Parameter(name, value=value)])


def test_centred_on_shutdown_in_process(ros_context, executor):
    helm, node = rig(ros_context, executor)
    helm.hold(lambda: helm.angle() == pytest.approx(-0.3), "turning", command=0.3)
    executor.remove_node(node)
    node.destroy_node()
    spin_until(executor, lambda: helm.angle() == 0.0, 10.0, "the centring command")


def test_centred_on_sigint_of_the_executable(ros_context, executor, launch):
    helm = Helm(ros_context, executor)
    proc = launch.start([sys.executable, "-m", "sail_boat.nodes.rudder_node", "--ros-args", "-r", f"__ns:={NS}"],
                        name="rudder_node")
    wait_for_count(executor, helm.cmd.get_subscription_count, 1, 30.0, "the rudder's cmd_vel subscription")
    helm.hold(lambda: helm.angle() == pytest.approx(-0.3), "turning", command=0.3, timeout_s=30.0)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=15) == 0, launch.log(proc)
    spin_until(executor, lambda: helm.angle() == 0.0, 10.0, "the centring command on shutdown")
