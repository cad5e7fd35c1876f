"""web_console_node through an executor: what it hears (world, odom, events, phase, progress, summed reward, what
teleop_node's keys steer) in its JSON, the phase changes and the release logged once each, the page's keys on
keyboard/key, its URL on ~/url, malformed input counted, a taken port refused."""

from __future__ import annotations

import http.client
import json
import os
import socket

from nav_msgs.msg import Odometry
import pytest
from rcl_interfaces.msg import Log
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_common.clock import frame_stamp
from sail_common.description import publish_world
from sail_common.messages import set_yaw
from sail_common.qos import COMMAND, LATCHED, SENSOR
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from sail_sim.core import WorldConfig, default_course, describe
from sail_teleop.nodes.web_console_node import KEY_TOPIC, WebConsoleNode
from std_msgs.msg import Float64MultiArray, String

NS = f"/web_console_test_{os.getpid()}"  # a namespace of this test run's own
WORLD = describe(WorldConfig(), default_course(), ("teacher", "robot1"))
ANY_PORT = [Parameter("port", value=0)]


def get_state(node: WebConsoleNode) -> dict:
    connection = http.client.HTTPConnection("127.0.0.1", node.server.port, timeout=10.0)
    connection.request("GET", "/state")
    body = connection.getresponse().read()
    connection.close()
    return json.loads(body)


def post_key(node: WebConsoleNode, key: str) -> dict:
    connection = http.client.HTTPConnection("127.0.0.1", node.server.port, timeout=10.0)
    connection.request("POST", "/key", json.dumps({"key": key}), {"Content-Type": "application/json"})
    body = connection.getresponse().read()
    connection.close()
    return json.loads(body)


def odom(frame: int, x: float, y: float, yaw: float) -> Odometry:
    msg = Odometry()
    msg.header.stamp = frame_stamp(frame, WORLD.frame_rate_hz)
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    set_yaw(msg.pose.pose.orientation, yaw)
    msg.twist.twist.linear.x = 2.0
    msg.twist.twist.angular.z = 0.5
    return msg


def test_what_the_node_hears_is_what_the_page_gets_and_keys_go_out(ros_context, executor):
    probe = Node("web_console_probe", context=ros_context, namespace=NS)
    executor.add_node(probe)
    world_publisher = publish_world(probe, WORLD)  # noqa: F841 - kept alive: latched
    console = WebConsoleNode(context=ros_context, namespace=NS, parameter_overrides=ANY_PORT)
    executor.add_node(console)
    urls = MessageCollector(probe, String, f"{NS}/sail_web_console/url", LATCHED)
    assert urls.wait(executor, 1)[0].data == console.url == f"http://127.0.0.1:{console.server.port}/"
    spin_until(executor, lambda: console.world.description is not None, 10.0, "the world description")
    odom_pub = probe.create_publisher(Odometry, "teacher/odom", SENSOR)
    event_pub = probe.create_publisher(String, "teacher/event", SENSOR)
    phase_pub = probe.create_publisher(String, "sail_agent/phase", LATCHED)
    reward_pub = probe.create_publisher(Float64MultiArray, "sail_agent/summed_reward", LATCHED)
    for publisher in (odom_pub, event_pub, phase_pub, reward_pub):
        wait_for_count(executor, publisher.get_subscription_count, 1, what=f"console on {publisher.topic_name}")
    odom_pub.publish(odom(12, 3.0, -4.0, 0.25))
    event_pub.publish(String(data="target_reached:east"))
    phase_pub.publish(String(data="teach"))
    reward_pub.publish(Float64MultiArray(data=[1000.0, -987.0]))

    def heard() -> bool:
        state = get_state(console)
        teacher = state["boats"]["teacher"]
        return (teacher["x"] == 3.0 and teacher["target_name"] == "west" and state["phase"] == "teach"
                and state["rewards"]["rows"] == [[1000.0, -987.0]])

    spin_until(executor, heard, 10.0, "the console's state to show what was published")
    state = get_state(console)
    assert state["frame"] == 12 and state["boats"]["teacher"]["yaw"] == pytest.approx(0.25)
    assert state["boats"]["teacher"]["speed"] == 2.0 and state["boats"]["teacher"]["yaw_rate"] == 0.5
    assert state["world"]["boats"] == ["teacher", "robot1"]

    keys = MessageCollector(probe, String, KEY_TOPIC, COMMAND)
    wait_for_count(executor, console.key_publisher.get_subscription_count, 1, what="key subscriber")
    assert post_key(console, "ArrowLeft") == {"published": "left"}
    assert post_key(console, " ") == {"published": "space"}
    assert [m.data for m in keys.wait(executor, 2)] == ["left", "space"]
    counted = get_state(console)["keys"]
    assert (counted["sent"], counted["last"]) == (2, "space")


def test_a_bad_odom_is_counted_not_shown(ros_context, executor):
    probe = Node("web_console_probe", context=ros_context, namespace=NS)
    executor.add_node(probe)
    world_publisher = publish_world(probe, WORLD)  # noqa: F841 - kept alive: latched
    console = WebConsoleNode(context=ros_context, namespace=NS, parameter_overrides=ANY_PORT)
    executor.add_node(console)
    spin_until(executor, lambda: console.world.description is not None, 10.0, "the world description")
    odom_pub = probe.create_publisher(Odometry, "robot1/odom", SENSOR)
    wait_for_count(executor, odom_pub.get_subscription_count, 1, what="console on robot1/odom")
    bad = odom(3, float("nan"), 0.0, 0.0)
    odom_pub.publish(bad)
    spin_until(executor, lambda: console.faults.counts, 10.0, "a counted fault")
    assert console.faults.counts == {"robot1/odom:non-finite position": 1}
    assert get_state(console)["boats"]["robot1"]["x"] is None


def test_a_taken_port_is_refused_with_the_reason(ros_context):
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen()
    try:
        with pytest.raises(InvalidParameterValueException, match="0 = any free port"):
            WebConsoleNode(context=ros_context, namespace=NS,
                           parameter_overrides=[Parameter("port", value=holder.getsockname()[1])])
    finally:
        holder.close()


def progress_text(phase: str, step: int, rounds: int, left: int, anchor: int = 0, released: bool = False) -> str:
    return json.dumps({"phase": phase, "step": step, "teacher_rounds": rounds, "teacher_rounds_left": left,
                       "anchor_steps_left": anchor, "released": released})


def test_progress_and_steering_are_shown_and_the_phase_changes_and_release_logged_once(ros_context, executor):
    probe = Node("web_console_probe", context=ros_context, namespace=NS)
    executor.add_node(probe)
    world_publisher = publish_world(probe, WORLD)  # noqa: F841 - kept alive: latched
    logs = MessageCollector(probe, Log, "/rosout", COMMAND)  # what the node prints in the terminal
    console = WebConsoleNode(context=ros_context, namespace=NS, parameter_overrides=ANY_PORT)
    executor.add_node(console)
    name = console.get_logger().name

    def logged() -> list[str]:
        return [m.msg for m in logs.messages if m.name == name]

    spin_until(executor, lambda: any(line.startswith("teacher's console at") for line in logged()), 10.0,
               "the console's first log line on /rosout")
    spin_until(executor, lambda: console.world.description is not None, 10.0, "the world description")
    assert get_state(console)["progress"]["lines"] == [
        "teacher rounds: 0 done (rounds left unknown: no progress from the agent yet)", "waiting for the agent's phase"]
    assert get_state(console)["steering"]["text"] == "press an arrow key to start (teleop_node not heard yet)"
    progress_pub = probe.create_publisher(String, "sail_agent/progress", LATCHED)
    phase_pub = probe.create_publisher(String, "sail_agent/phase", LATCHED)
    steering_pub = probe.create_publisher(String, "sail_teleop/steering", LATCHED)
    for publisher in (progress_pub, phase_pub, steering_pub):
        wait_for_count(executor, publisher.get_subscription_count, 1, what=f"console on {publisher.topic_name}")
    progress_pub.publish(String(data=progress_text("teach", 1600, 1, 10)))
    spin_until(executor, lambda: get_state(console)["progress"]["teacher_rounds_left"] == 10, 10.0, "the progress")
    phase_pub.publish(String(data="teach"))  # the phase the progress said: nothing new to log
    spin_until(executor, lambda: get_state(console)["phase"] == "teach", 10.0, "the phase")
    progress_pub.publish(String(data=progress_text("anchor", 17_600, 11, 0, anchor=4000, released=True)))
    released = "robots released at step 17,600: they sail on their own"
    spin_until(executor, lambda: released in logged(), 10.0, "the release logged")
    assert [line for line in logged() if not line.startswith("teacher's console")] == [
        "phase teach at step 1,600", "teaching round 1 done, 10 left before the robots are released",
        "phase anchor at step 17,600", released]
    view = get_state(console)["progress"]
    assert (view["released"], view["released_at_step"], view["teacher_rounds"], view["anchor_s_left"]) == (
        True, 17_600, 11, 100.0)
    steering_pub.publish(String(data=json.dumps({"started": True, "selected": "robot1", "robots": ["robot1"]})))
    spin_until(executor, lambda: get_state(console)["steering"]["status"] is not None, 10.0, "the steering")
    assert get_state(console)["steering"]["text"] == ("the keys steer robot1 (taken over; 0 or t gives the keys back "
                                                      "to teacher)")


def test_malformed_progress_and_steering_are_counted_not_shown(ros_context, executor):
    probe = Node("web_console_probe", context=ros_context, namespace=NS)
    executor.add_node(probe)
    console = WebConsoleNode(context=ros_context, namespace=NS, parameter_overrides=ANY_PORT)
    executor.add_node(console)
    progress_pub = probe.create_publisher(String, "sail_agent/progress", LATCHED)
    steering_pub = probe.create_publisher(String, "sail_teleop/steering", LATCHED)
    for publisher in (progress_pub, steering_pub):
        wait_for_count(executor, publisher.get_subscription_count, 1, what=f"console on {publisher.topic_name}")
    progress_pub.publish(String(data=progress_text("sailing", 1, 0, 0)))
    steering_pub.publish(String(data="{"))
    spin_until(executor, lambda: console.faults.total == 2, 10.0, "two counted faults")
    assert console.faults.counts == {"sail_agent/progress:not the agent's progress JSON": 1,
                                     "sail_teleop/steering:not teleop_node's steering JSON": 1}
    state = get_state(console)
    assert (state["progress"]["known"], state["steering"]["status"]) == (False, None)
