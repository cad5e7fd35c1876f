"""person_node through an executor: the keys of every frame are the core's (PersonTeacher's, frame by frame), a
boat the world lacks and bad parameters are refused, bad odom is counted, the stop key on shutdown; and with
sim_node in realtime and teleop_node in this process, the teacher boat sails a round through /keyboard/key, and in
the agent's ANCHOR phase the person takes a robot over by its selection key and gives it back."""

from __future__ import annotations

import json
import math
import os

from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_common.clock import frame_stamp
from sail_common.description import publish_world
from sail_common.messages import set_yaw
from sail_common.qos import COMMAND, LATCHED, LOCKSTEP, SENSOR
from sail_common.records import TAKEOVER
from sail_common.testing import MessageCollector, compiled_kernels, spin_until, wait_for_count
from sail_common.world import WorldMismatch
from sail_sim.core import World, WorldConfig, default_course, describe
from sail_sim.nodes.sim_node import SimNode
from sail_teleop.core import PersonConfig, PersonTeacher
from sail_teleop.nodes.person_node import PersonNode
from sail_teleop.nodes.teleop_node import KEY_TOPIC, TeleopNode
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String

NS = f"/person_test_{os.getpid()}"  # a namespace of this test run's own: no other graph can cross-talk
PERSON = PersonConfig(seed=3, wrong_press_fraction=0.1, late_press_fraction=0.1)
PERSON_PARAMETERS = [Parameter("seed", value=PERSON.seed), Parameter("wrong_press_fraction", value=0.1),
                     Parameter("late_press_fraction", value=0.1)]


def odom_msg(k: int, pose, velocity) -> Odometry:
    msg = Odometry()
    msg.header.stamp = frame_stamp(k, 40.0)
    msg.header.frame_id = "map"
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(pose[0]), float(pose[1])
    set_yaw(msg.pose.pose.orientation, float(pose[2]))
    msg.twist.twist.linear.x, msg.twist.twist.linear.y = float(velocity[0]), float(velocity[1])
    return msg


def wind_msg(k: int, wind) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp = frame_stamp(k, 40.0)
    msg.header.frame_id = "map"
    msg.vector.x, msg.vector.y = float(wind[0]), float(wind[1])
    return msg


class Rig:
    """A person node, and a probe that publishes the world, odom and wind and collects the keys."""

    def __init__(self, ros_context, executor, boats=("teacher",), overrides=()):
        self.executor = executor
        self.probe = Node("person_probe", context=ros_context, namespace=NS)
        self.world_publisher = publish_world(self.probe, describe(WorldConfig(), default_course(), boats))
        self.node = PersonNode(context=ros_context, namespace=NS,
                               parameter_overrides=[Parameter("mode", value="lockstep"), *overrides])
        executor.add_node(self.node)
        executor.add_node(self.probe)
        self.odom = self.probe.create_publisher(Odometry, "teacher/odom", LOCKSTEP)
        self.wind = self.probe.create_publisher(Vector3Stamped, "wind", LOCKSTEP)
        self.keys = MessageCollector(self.probe, String, KEY_TOPIC, COMMAND)

    def wait_configured(self) -> Rig:
        spin_until(self.executor, lambda: self.node.publisher is not None, 10.0, "the world description")
        for pub in (self.odom, self.wind):
            wait_for_count(self.executor, pub.get_subscription_count, 1, what=f"{pub.topic_name} subscription")
        wait_for_count(self.executor, self.node.publisher.get_subscription_count, 1, what="key subscription")
        # A hand on the keys: the stop key once a listener is there, before any frame.
        spin_until(self.executor, lambda: len(self.keys.messages) == self.node.keys_sent == 1, 10.0, "the start key")
        assert self.keys.messages[0].data == "space"
        return self

    def frame(self, k: int, pose, velocity, wind) -> list[str]:
        """Frame k as the sim publishes it; the keys the node typed for it."""
        before = len(self.keys.messages)
        self.wind.publish(wind_msg(k, wind))
        self.odom.publish(odom_msg(k, pose, velocity))
        spin_until(self.executor, lambda: self.node.frames_answered == k + 1, 10.0, f"frame {k} seen")
        spin_until(self.executor, lambda: len(self.keys.messages) == self.node.keys_sent, 10.0, "its keys")
        return [m.data for m in self.keys.messages[before:]]


def test_the_nodes_keys_are_the_cores_frame_by_frame(ros_context, executor):
    """Frames of a World sailed by a PersonTeacher (the same seed and shares) in: the node types, frame by frame,
    exactly the keys the teacher typed; on shutdown it lets go with the stop key."""
    rig = Rig(ros_context, executor, overrides=PERSON_PARAMETERS).wait_configured()
    course, world_config = default_course(), WorldConfig()
    world, teacher = World(world_config, course, ("teacher",)), PersonTeacher(course, world_config, person=PERSON)
    expected, typed, cmd = [], [], np.zeros(1)
    for k in range(800):
        obs = world.observe()
        pose, velocity, wind = obs.pose[0].copy(), obs.velocity_body[0].copy(), obs.true_wind_map.copy()
        typed.append(rig.frame(k, pose, velocity, wind))
        cmd[0] = teacher.yaw_rates_radps[teacher.act(pose, velocity, wind)]
        expected.append(list(teacher.last_keys))
        world.step(cmd)
    assert typed == expected
    assert sum(map(len, typed)) > 50 and {"left", "right", "space"} <= {key for keys in typed for key in keys}
    assert rig.node.person.state() == teacher.person.state()
    sent = rig.node.keys_sent
    rig.node.on_shutdown()
    rig.keys.wait(executor, sent + 1)
    assert rig.keys.messages[-1].data == "space"


def test_a_boat_the_world_does_not_have_is_refused(ros_context, executor):
    Rig(ros_context, executor, boats=("robot1", "robot2"))
    with pytest.raises(WorldMismatch, match="person_node sails 'teacher'"):
        spin_until(executor, lambda: False, 10.0, "the world description")


@pytest.mark.parametrize("robots", [["robot3"], ["teacher"], ["robot1", "robot1"]])
def test_robots_to_take_over_the_world_does_not_have_are_refused(ros_context, executor, robots):
    Rig(ros_context, executor, boats=("teacher", "robot1"), overrides=[Parameter("takeover_boats", value=robots)])
    with pytest.raises(WorldMismatch, match=r"takes over \["):
        spin_until(executor, lambda: False, 10.0, "the world description")


@pytest.mark.parametrize("name, value, match", [("reaction_min_s", 0.3, "must not exceed reaction_mean_s"),
                                                ("wrong_press_fraction", 2.0, "out of range"),
                                                ("sweep_step_deg", 0.0, "sweep_step_deg")])
def test_bad_parameters_are_refused(ros_context, name, value, match):
    with pytest.raises(InvalidParameterValueException, match=match):
        PersonNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])


def test_bad_odom_is_counted_and_not_seen(ros_context, executor):
    rig = Rig(ros_context, executor).wait_configured()
    faults = MessageCollector(rig.probe, String, f"{NS}/sail_person/input_faults", LATCHED)
    wind = WorldConfig().true_wind_map()
    rig.wind.publish(wind_msg(1, wind))
    rig.odom.publish(odom_msg(1, (math.nan, 0.0, 0.0), (0.0, 0.0)))
    spin_until(executor, lambda: faults.messages and json.loads(faults.messages[-1].data), 10.0, "a fault count")
    assert json.loads(faults.messages[-1].data) == {"teacher/odom:non-finite position": 1}
    rig.frame(0, (0.0, 10.0, 0.0), (0.0, 0.0), wind)  # the next good frame is seen, and only it
    assert rig.node.frames_answered == 1


def test_the_teacher_boat_sails_a_round_through_teleop_node(ros_context, executor):
    """sim_node (realtime), person_node and teleop_node on one executor: the person's keys on /keyboard/key,
    teleop_node's commands on teacher/cmd_vel, the sim's events on teacher/event, until a round is complete."""
    sim = SimNode(context=ros_context, namespace=NS, parameter_overrides=[
        Parameter("mode", value="realtime"), Parameter("boats", value=["teacher"]),
        Parameter("publish_scans", value=False)])
    teleop = TeleopNode(context=ros_context, namespace=NS, parameter_overrides=[
        Parameter("cmd_vel_topic", value="teacher/cmd_vel")])
    person = PersonNode(context=ros_context, namespace=NS, parameter_overrides=[Parameter("mode", value="realtime")])
    probe = Node("person_rounds_probe", context=ros_context, namespace=NS)
    events = MessageCollector(probe, String, "teacher/event", SENSOR)
    commands = MessageCollector(probe, TwistStamped, "teacher/cmd_vel", COMMAND)
    keys = MessageCollector(probe, String, KEY_TOPIC, COMMAND)
    for node in (sim, teleop, person, probe):
        executor.add_node(node)
    spin_until(executor, lambda: person.publisher is not None, 30.0, "person_node's world")
    kernels = compiled_kernels("sail_teleop")

    def names() -> list[str]:
        return [m.data.split(":")[0] for m in events.messages]

    spin_until(executor, lambda: "round_complete" in names(), 180.0,
               lambda: f"a round_complete event (heard {names()} after {sim.frames_published} frames)")
    spin_until(executor, lambda: len(keys.messages) == person.keys_sent, 10.0, "every key typed")
    rates = {m.twist.angular.z for m in commands.messages}
    turn_rate = sim.world.config.max_yaw_rate_radps
    print(f"\n[person_node] a round in {sim.frames_published} frames: {person.keys_sent} keys, "
          f"{person.person.decisions} decisions, {names().count('boundary_contact')} boundary contacts")
    assert rates == {turn_rate, 0.0, -turn_rate}  # teleop_node turned both ways on the person's keys
    assert names().count("target_reached") >= 2 and "stall" not in names()
    assert {m.data for m in keys.messages} <= {"left", "right", "space"}
    assert compiled_kernels("sail_teleop") == kernels  # nothing typed anew while it sailed


ROBOTS = ["robot1", "robot2"]


class AgentStandIn:
    """A probe in the agent's place: the latched phase ``anchor``, and each robot sailed with teleop_node's
    takeover record while it is in control, straight otherwise (as agent_node sails a robot taken over)."""

    def __init__(self, ros_context, executor):
        self.node = Node("person_takeover_probe", context=ros_context, namespace=NS)
        self.phase = self.node.create_publisher(String, "sail_agent/phase", LATCHED)
        self.records: dict[str, list[tuple[float, float]]] = {robot: [] for robot in ROBOTS}
        self.commands = {robot: self.node.create_publisher(TwistStamped, f"{robot}/cmd_vel", COMMAND)
                         for robot in ROBOTS}
        for robot in ROBOTS:
            self.node.create_subscription(PointCloud2, f"{robot}/takeover", lambda m, r=robot: self._on_record(r, m),
                                          COMMAND)
        self.keys = MessageCollector(self.node, String, KEY_TOPIC, COMMAND)
        executor.add_node(self.node)

    def _on_record(self, robot: str, msg: PointCloud2) -> None:
        assert TAKEOVER.fault(msg) is None
        in_control, yaw_rate = (float(v) for v in TAKEOVER.values(msg))
        self.records[robot].append((in_control, yaw_rate))
        command = TwistStamped()
        command.header.stamp = msg.header.stamp
        command.header.frame_id = f"{robot}/base_link"
        command.twist.angular.z = yaw_rate if in_control else 0.0
        self.commands[robot].publish(command)

    def typed(self) -> list[str]:
        return [m.data for m in self.keys.messages]


def test_in_anchor_the_person_takes_a_robot_heading_for_the_shore_over_by_keys(ros_context, executor):
    """sim_node (realtime), person_node and teleop_node (both takeover_boats [robot1, robot2]) on one executor, a
    probe in the agent's place; the teacher's boat and robot2 anchored, robot1 12 m from the east shore heading for
    it: the person types 1, teleop_node's robot1 records are in control with the held turns while the person steers
    it clear, then 0, and robot1 is no longer in control; robot2 never is."""
    sim = SimNode(context=ros_context, namespace=NS, parameter_overrides=[
        Parameter("mode", value="realtime"), Parameter("boats", value=["teacher", *ROBOTS]),
        Parameter("publish_scans", value=False)])
    sim.world.set_anchored("teacher", True)
    sim.world.set_anchored("robot2", True)
    sim.world.place_boat("robot1", 88.0, 0.0, 0.0, velocity_body_mps=(2.0, 0.0))
    teleop = TeleopNode(context=ros_context, namespace=NS, parameter_overrides=[
        Parameter("cmd_vel_topic", value="teacher/cmd_vel"), Parameter("takeover_boats", value=ROBOTS)])
    person = PersonNode(context=ros_context, namespace=NS, parameter_overrides=[
        Parameter("mode", value="realtime"), Parameter("takeover_boats", value=ROBOTS),
        Parameter("takeover_hold_s", value=2.0), Parameter("takeover_no_progress_s", value=1000.0)])
    agent = AgentStandIn(ros_context, executor)
    agent.phase.publish(String(data="anchor"))
    for node in (sim, teleop, person):
        executor.add_node(node)
    spin_until(executor, lambda: person.phase == "anchor", 30.0, "person_node's phase")
    spin_until(executor, lambda: "1" in agent.typed(), 30.0, lambda: f"key 1 (typed {agent.typed()[-20:]})")
    spin_until(executor, lambda: "0" in agent.typed(), 30.0, lambda: f"key 0 (typed {agent.typed()[-20:]})")
    given_back = len(agent.records["robot1"])
    spin_until(executor, lambda: len(agent.records["robot1"]) >= given_back + 40, 10.0, "records after the 0")
    control = [in_control for in_control, _ in agent.records["robot1"]]
    taken = control.index(1.0)
    held = control[taken:].index(0.0)
    turn_rate = float(np.float32(sim.world.config.max_yaw_rate_radps))  # a record's values are float32
    rates = {rate for in_control, rate in agent.records["robot1"] if in_control}
    print(f"\n[person_node] robot1 taken over at record {taken} for {held} records; keys {agent.typed()[:12]}...")
    assert [key for key in agent.typed() if key in {"0", "1", "2"}] == ["1", "0"]
    assert set(control[:taken]) == {0.0} and set(control[taken:taken + held]) == {1.0}
    assert set(control[taken + held:]) == {0.0} and held >= 80  # the hold of 2 s at least
    assert rates <= {turn_rate, 0.0, -turn_rate} and rates - {0.0}  # steered with the turn keys
    assert {in_control for in_control, _ in agent.records["robot2"]} == {0.0}
    assert teleop.steering.selected is None
    assert sim.world.observe().pose[1, 0] < 95.0  # robot1 kept off the east shore (x = 100)
