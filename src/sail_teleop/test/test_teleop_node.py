"""teleop_node through an executor: the world's rate and turn rate, keys in, TwistStamped stamped with the newest
/clock out, nothing before the first key, zero after the hold, zero on shutdown; the selection keys and the
robots' takeover records, one per /clock."""

from __future__ import annotations

import json
import math
import os
import signal
import sys

from geometry_msgs.msg import TwistStamped
import numpy as np
import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sail_common.clock import frame_stamp, stamp_ns
from sail_common.description import publish_world
from sail_common.qos import COMMAND, LATCHED, LOCKSTEP, SENSOR
from sail_common.records import TAKEOVER
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from sail_common.world import WorldMismatch
from sail_sim.core import WorldConfig, default_course, describe
from sail_teleop.nodes.teleop_node import KEY_TOPIC, TeleopNode
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String

NS = f"/teleop_test_{os.getpid()}"  # a namespace of this test run's own: no other graph can cross-talk
CMD = "teacher/cmd_vel"  # relative, inside NS
BASE = [Parameter("cmd_vel_topic", value=CMD)]
WORLD = describe(WorldConfig(), default_course(), ("teacher",))
RATE = WORLD.turn_rate_radps


def yaw(msg: TwistStamped) -> float:
    return msg.twist.angular.z


class Probe:
    """A test node that publishes the world, /clock and keys, and collects the teleop's commands."""

    def __init__(self, ros_context, executor, world=WORLD):
        self.executor = executor
        self.world = world
        self.node = Node("teleop_probe", context=ros_context, namespace=NS)
        executor.add_node(self.node)
        self.world_publisher = publish_world(self.node, world)
        self.clock = self.node.create_publisher(Clock, "/clock", LOCKSTEP)
        self.keys = self.node.create_publisher(String, KEY_TOPIC, COMMAND)
        self.commands = MessageCollector(self.node, TwistStamped, CMD, COMMAND)

    def tick(self, frame: int) -> None:
        self.clock.publish(Clock(clock=frame_stamp(frame, self.world.frame_rate_hz)))

    def press(self, key: str) -> None:
        self.keys.publish(String(data=key))


class Rig(Probe):
    """A teleop node under a probe, commands flowing (frame 1 on /clock, the first key pressed: a stop key)."""

    def __init__(self, ros_context, executor, overrides=(), world=WORLD):
        super().__init__(ros_context, executor, world)
        self.teleop = TeleopNode(context=ros_context, parameter_overrides=BASE + list(overrides), namespace=NS)
        executor.add_node(self.teleop)
        spin_until(executor, lambda: self.teleop.keys is not None, 10.0, "the world description")
        wait_for_count(executor, self.keys.get_subscription_count, 1, what="teleop key subscription")
        wait_for_count(executor, self.clock.get_subscription_count, 1, what="teleop /clock subscription")
        self.tick(1)
        self.press("space")
        self.commands.wait(executor, 1)  # the timer runs: commands flow after the first key

    def wait_yaw(self, value: float, timeout_s: float = 10.0) -> int:
        """Spin until a command with ``value`` arrives after the ones seen so far; return its index."""
        start = len(self.commands.messages)

        def arrived():
            return any(math.isclose(yaw(m), value, abs_tol=1e-12) for m in self.commands.messages[start:])

        spin_until(self.executor, arrived, timeout_s, f"a command of {value} rad/s")
        return next(i for i in range(start, len(self.commands.messages))
                    if math.isclose(yaw(self.commands.messages[i]), value, abs_tol=1e-12))


def test_defaults_rate_and_turn_rate_from_the_world(ros_context, executor):
    plain = TeleopNode(context=ros_context, namespace=NS)
    assert plain.get_parameter("cmd_vel_topic").value == "/teacher/cmd_vel"  # absolute: the teacher boat's
    for name in ("turn_rate_radps", "frame_rate_hz", "stamped"):  # the world's, or always stamped
        assert not plain.has_parameter(name)
    plain.destroy_node()
    rig = Rig(ros_context, executor)
    assert rig.teleop.timer.timer_period_ns == 25_000_000  # 40 fps
    assert rig.teleop.keys.turn_rate_radps == RATE == pytest.approx(math.radians(40.0))
    assert all(yaw(m) == 0.0 for m in rig.commands.messages)  # no key: zero
    assert {m.header.frame_id for m in rig.commands.messages} == {"teacher/base_link"}


def test_turn_rate_and_rate_follow_a_world_at_20_frames_per_second(ros_context, executor):
    world = describe(WorldConfig(frame_rate_hz=20.0), default_course(), ("teacher",))
    rig = Rig(ros_context, executor, [Parameter("hold_timeout_s", value=5.0)], world=world)
    assert rig.teleop.timer.timer_period_ns == 50_000_000
    rig.press("left")
    rig.wait_yaw(world.turn_rate_radps)
    assert world.turn_rate_radps == pytest.approx(math.radians(20.0))  # 1 deg per frame at 20 fps
    assert rig.teleop.keys.command(rig.teleop._now_s()) == world.turn_rate_radps


def test_no_command_before_the_first_clock(ros_context, executor):
    """Before any /clock there is no frame to answer: the timer's tick publishes nothing. The first command
    received (one writer, reliable, in order) is then the answer to the first frame heard."""
    probe = Probe(ros_context, executor)
    teleop = TeleopNode(context=ros_context, parameter_overrides=BASE + [Parameter("wait_for_first_key", value=False)],
                        namespace=NS)
    executor.add_node(teleop)
    spin_until(executor, lambda: teleop.timer is not None, 10.0, "the world description")
    wait_for_count(executor, teleop.publisher.get_subscription_count, 1, what="command subscriber")
    wait_for_count(executor, probe.clock.get_subscription_count, 1, what="teleop /clock subscription")
    for _ in range(3):
        teleop._publish_command()  # what the timer calls
    probe.tick(4)
    first = probe.commands.wait(executor, 1)[0]
    assert stamp_ns(first.header.stamp) == stamp_ns(frame_stamp(4, 40.0))


def test_commands_are_stamped_with_the_newest_clock(ros_context, executor):
    rig = Rig(ros_context, executor)
    assert stamp_ns(rig.commands.messages[0].header.stamp) == stamp_ns(frame_stamp(1, 40.0))
    for frame in (5, 6, 12_345):
        rig.tick(frame)
        want = stamp_ns(frame_stamp(frame, 40.0))
        spin_until(executor, lambda w=want: stamp_ns(rig.commands.messages[-1].header.stamp) == w, 10.0,
                   f"a command of frame {frame}")
        seen = len(rig.commands.messages)
        rig.commands.wait(executor, seen + 2)  # the timer goes on answering that frame until the next comes
        assert {stamp_ns(m.header.stamp) for m in rig.commands.messages[seen - 1:]} == {want}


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


def test_bindings_are_parameters_and_change_live(ros_context, executor):
    rig = Rig(ros_context, executor, [Parameter("left_keys", value=["a"]), Parameter("hold_timeout_s", value=0.3)])
    rig.press("a")
    rig.wait_yaw(RATE)
    rig.wait_yaw(0.0)
    result = rig.teleop.set_parameters([Parameter("right_keys", value=["a"])])[0]
    assert not result.successful and "bound twice" in result.reason
    assert rig.teleop.set_parameters([Parameter("right_keys", value=["d"])])[0].successful
    rig.press("d")
    rig.wait_yaw(-RATE)


def test_bad_values_refused_at_start(ros_context):
    with pytest.raises(InvalidParameterValueException, match="bound twice"):
        TeleopNode(context=ros_context, parameter_overrides=[Parameter("stop_keys", value=["left"])], namespace=NS)
    with pytest.raises(InvalidParameterValueException):
        TeleopNode(context=ros_context, parameter_overrides=[Parameter("hold_timeout_s", value=-1.0)], namespace=NS)


def test_malformed_keys_are_counted_not_fatal(ros_context, executor):
    rig = Rig(ros_context, executor)
    faults = MessageCollector(rig.node, String, f"{NS}/sail_teleop/input_faults", LATCHED)
    rig.press("")
    rig.press("k" * 100)
    spin_until(executor, lambda: faults.messages and sum(json.loads(faults.messages[-1].data).values()) == 2,
               10.0, "two counted faults")
    rig.press("left")
    rig.wait_yaw(RATE)


def test_zero_on_shutdown_in_process(ros_context, executor):
    rig = Rig(ros_context, executor, [Parameter("hold_timeout_s", value=5.0)])
    rig.press("left")
    rig.wait_yaw(RATE)
    rig.tick(7)
    spin_until(executor, lambda: stamp_ns(rig.commands.messages[-1].header.stamp) == stamp_ns(frame_stamp(7, 40.0)),
               10.0, "a command of frame 7")
    executor.remove_node(rig.teleop)
    rig.teleop.destroy_node()  # what the graph runner does: destroy sends the zero too
    spin_until(executor, lambda: yaw(rig.commands.messages[-1]) == 0.0, 10.0, "the zero command")
    assert stamp_ns(rig.commands.messages[-1].header.stamp) == stamp_ns(frame_stamp(7, 40.0))


def test_zero_on_sigint_of_the_executable(ros_context, executor, launch):
    probe = Probe(ros_context, executor)
    proc = launch.start([sys.executable, "-m", "sail_teleop.nodes.teleop_node", "--ros-args", "-r", f"__ns:={NS}",
                         "-p", f"cmd_vel_topic:={CMD}", "-p", "hold_timeout_s:=5.0"], name="teleop_node")
    wait_for_count(executor, probe.keys.get_subscription_count, 1, 30.0, "teleop key subscription")
    wait_for_count(executor, probe.clock.get_subscription_count, 1, 30.0, "teleop /clock subscription")
    probe.tick(3)
    probe.press("space")  # the first key: commands start
    probe.commands.wait(executor, 1, timeout_s=30.0)

    def turning() -> bool:
        probe.press("left")
        executor.spin_once(timeout_sec=0.05)
        return bool(probe.commands.messages) and yaw(probe.commands.messages[-1]) == RATE

    spin_until(executor, turning, 10.0, "a full left turn")
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=15) == 0, launch.log(proc)
    spin_until(executor, lambda: yaw(probe.commands.messages[-1]) == 0.0, 10.0, "the zero command on shutdown")


def steering_of(collector: MessageCollector) -> dict:
    return json.loads(collector.messages[-1].data)


def test_nothing_before_the_first_key_then_commands(ros_context, executor):
    """With wait_for_first_key (the default) the teacher boat gets no command before a turn or stop key: the timer's
    ticks at frame 4 publish nothing; the first command received (one writer, reliable, in order) answers frame 9,
    the frame heard when the first key came. ~/steering says when it started."""
    probe = Probe(ros_context, executor)
    teleop = TeleopNode(context=ros_context, parameter_overrides=BASE, namespace=NS)
    executor.add_node(teleop)
    steering = MessageCollector(probe.node, String, f"{NS}/sail_teleop/steering", LATCHED)
    spin_until(executor, lambda: teleop.timer is not None, 10.0, "the world description")
    assert steering.wait(executor, 1)[0].data == json.dumps(
        {"started": False, "selected": None, "robots": [], "teacher_keys": ["0", "t"]})
    wait_for_count(executor, teleop.publisher.get_subscription_count, 1, what="command subscriber")
    wait_for_count(executor, probe.keys.get_subscription_count, 1, what="teleop key subscription")
    wait_for_count(executor, probe.clock.get_subscription_count, 1, what="teleop /clock subscription")
    for frame in (4, 9):
        probe.tick(frame)
        want = frame_stamp(frame, 40.0)
        spin_until(executor, lambda w=want: teleop.newest_frame == w, 10.0, f"teleop to hear frame {frame}")
        for _ in range(3):
            teleop._publish_command()  # what the timer calls
        probe.press("x")  # bound to nothing: not a start
    probe.press("left")
    first = probe.commands.wait(executor, 1)[0]
    assert stamp_ns(first.header.stamp) == stamp_ns(frame_stamp(9, 40.0)) and yaw(first) == RATE
    spin_until(executor, lambda: steering_of(steering)["started"], 10.0, "~/steering to say it started")


def test_the_first_key_before_any_clock_answers_frame_0(ros_context, executor):
    """A world held at frame 0 for the teacher's first command may have sent its /clock before teleop_node
    listened: the first key, with no /clock heard, gives a command stamped 0 (frame 0's); without a key, none."""
    probe = Probe(ros_context, executor)
    teleop = TeleopNode(context=ros_context, parameter_overrides=BASE, namespace=NS)
    executor.add_node(teleop)
    spin_until(executor, lambda: teleop.timer is not None, 10.0, "the world description")
    wait_for_count(executor, teleop.publisher.get_subscription_count, 1, what="command subscriber")
    wait_for_count(executor, probe.keys.get_subscription_count, 1, what="teleop key subscription")
    teleop._publish_command()  # what the timer calls
    probe.press("space")
    first = probe.commands.wait(executor, 1)[0]
    assert teleop.newest_frame is None and stamp_ns(first.header.stamp) == 0 and yaw(first) == 0.0


def test_shutdown_before_the_first_key_sends_no_command(ros_context, executor):
    probe = Probe(ros_context, executor)
    teleop = TeleopNode(context=ros_context, parameter_overrides=BASE, namespace=NS)
    executor.add_node(teleop)
    spin_until(executor, lambda: teleop.timer is not None, 10.0, "the world description")
    sent = []
    teleop.publisher.publish = sent.append  # every command, the shutdown's zero included
    timer = teleop.timer
    executor.remove_node(teleop)
    teleop.on_shutdown()  # what the graph runner calls before destroying the node
    assert sent == [] and timer.is_canceled()
    del teleop.publisher.publish
    del probe


ROBOTS_WORLD = describe(WorldConfig(), default_course(), ("teacher", "robot1", "robot2"))


class TakeoverRig(Rig):
    """A rig whose teleop may take over robot1 and robot2; collects their records and ~/steering."""

    def __init__(self, ros_context, executor, overrides=()):
        Probe.__init__(self, ros_context, executor, ROBOTS_WORLD)  # Rig's start (a first key) is not wanted here
        self.records = {r: MessageCollector(self.node, PointCloud2, f"{r}/takeover", SENSOR)
                        for r in ("robot1", "robot2")}
        self.steering = MessageCollector(self.node, String, f"{NS}/sail_teleop/steering", LATCHED)
        self.teleop = TeleopNode(context=ros_context, namespace=NS, parameter_overrides=BASE + [
            Parameter("takeover_boats", value=["robot1", "robot2"]), *overrides])
        executor.add_node(self.teleop)
        spin_until(executor, lambda: self.teleop.keys is not None, 10.0, "the world description")
        for pub in self.teleop.takeover_publishers:
            wait_for_count(executor, pub.get_subscription_count, 1, what=f"a subscriber of {pub.topic_name}")
        wait_for_count(executor, self.keys.get_subscription_count, 1, what="teleop key subscription")
        wait_for_count(executor, self.clock.get_subscription_count, 1, what="teleop /clock subscription")
        self.steering.wait(executor, 1)  # the latched status heard: every later one is heard in order

    def frame_records(self, frame: int) -> dict[str, tuple[float, float]]:
        """Tick ``frame`` and return each robot's record of it (in_control, yaw rate)."""
        self.tick(frame)
        want = stamp_ns(frame_stamp(frame, 40.0))

        def of_frame(robot):
            return [m for m in self.records[robot].messages if stamp_ns(m.header.stamp) == want]

        spin_until(self.executor, lambda: all(of_frame(r) for r in self.records), 10.0, f"the records of {frame}")
        out = {}
        for robot in self.records:
            (msg,) = of_frame(robot)  # one record per robot and /clock
            assert TAKEOVER.fault(msg) is None
            out[robot] = tuple(float(v) for v in TAKEOVER.values(msg))
        return out

    def select(self, key: str, selected: str | None) -> None:
        self.press(key)
        spin_until(self.executor, lambda: self.steering.messages and steering_of(self.steering)["selected"]
                   == selected, 10.0, f"~/steering to say the keys steer {selected}")


RATE32 = float(np.float32(RATE))  # a record's values are float32


def test_takeover_records_one_per_clock_for_the_selected_robot(ros_context, executor):
    rig = TakeoverRig(ros_context, executor, [Parameter("hold_timeout_s", value=5.0)])
    assert rig.frame_records(1) == {"robot1": (0.0, 0.0), "robot2": (0.0, 0.0)}  # before any key: the agent's
    assert steering_of(rig.steering) == {"started": False, "selected": None, "robots": ["robot1", "robot2"],
                                         "teacher_keys": ["0", "t"]}
    rig.select("1", "robot1")
    assert rig.frame_records(2) == {"robot1": (1.0, 0.0), "robot2": (0.0, 0.0)}  # in control, straight
    rig.press("left")
    spin_until(executor, lambda: steering_of(rig.steering)["started"], 10.0, "the start")
    assert rig.frame_records(3) == {"robot1": (1.0, RATE32), "robot2": (0.0, 0.0)}
    start = len(rig.commands.messages)
    rig.commands.wait(executor, start + 3)
    assert {yaw(m) for m in rig.commands.messages[start:]} == {0.0}  # the teacher boat goes straight meanwhile
    rig.press("right")
    assert rig.frame_records(4) == {"robot1": (1.0, -RATE32), "robot2": (0.0, 0.0)}
    rig.select("2", "robot2")  # the held turn stays with robot1's selection: robot2 starts straight
    assert rig.frame_records(5) == {"robot1": (0.0, 0.0), "robot2": (1.0, 0.0)}
    rig.press("left")
    assert rig.frame_records(6) == {"robot1": (0.0, 0.0), "robot2": (1.0, RATE32)}
    rig.select("t", None)
    assert rig.frame_records(7) == {"robot1": (0.0, 0.0), "robot2": (0.0, 0.0)}
    rig.press("left")
    rig.wait_yaw(RATE)  # the keys steer the teacher boat again
    rig.select("2", "robot2")
    rig.select("0", None)


def test_a_digit_without_a_robot_selects_nothing(ros_context, executor):
    rig = TakeoverRig(ros_context, executor)
    rig.select("2", "robot2")
    rig.press("3")  # no third robot: not a selection key, bound to nothing
    rig.press("1")
    spin_until(executor, lambda: steering_of(rig.steering)["selected"] == "robot1", 10.0, "robot1 selected")
    assert [json.loads(m.data)["selected"] for m in rig.steering.messages] == [None, "robot2", "robot1"]


def test_selection_keys_cannot_be_bound_and_robots_must_be_the_worlds(ros_context, executor):
    with pytest.raises(InvalidParameterValueException, match="select the boat"):
        TeleopNode(context=ros_context, namespace=NS, parameter_overrides=[Parameter("left_keys", value=["t"])])
    with pytest.raises(InvalidParameterValueException, match="select the boat"):
        TeleopNode(context=ros_context, namespace=NS, parameter_overrides=[
            Parameter("takeover_boats", value=["robot1"]), Parameter("right_keys", value=["1"])])
    with pytest.raises(InvalidParameterValueException, match="distinct"):
        TeleopNode(context=ros_context, namespace=NS, parameter_overrides=[
            Parameter("takeover_boats", value=["robot1", "robot1"])])
    teleop = TeleopNode(context=ros_context, namespace=NS, parameter_overrides=[
        Parameter("takeover_boats", value=["robot1"])])
    result = teleop.set_parameters([Parameter("stop_keys", value=["1"])])[0]
    assert not result.successful and "select the boat" in result.reason
    probe = Probe(ros_context, executor)  # a world of the teacher alone
    executor.add_node(teleop)
    with pytest.raises(WorldMismatch, match="takeover_boats"):
        spin_until(executor, lambda: False, 10.0, "the world description")
    del probe
