"""The keyboard teacher's graph serves the teacher's web console, and the demo finds its URL on the graph."""

from __future__ import annotations

from rclpy.node import Node
from sail_bringup.demo import console_url
from sail_bringup.scenario import GraphConfig, graph_specs
from sail_common.qos import LATCHED
from std_msgs.msg import String


def test_the_keyboard_graph_has_the_console_and_the_autopilot_graph_not():
    specs = graph_specs(GraphConfig(teacher="keyboard", boats=("a", "b", "c"), teacher_boat="b"))
    console = [s for s in specs if s.executable == "web_console_node"]
    assert len(console) == 1 and console[0].package == "sail_teleop"
    assert console[0].parameters == {"teacher_boat": "b", "port": 0}  # any free port: two demos never collide
    assert "web_console_node" not in {s.executable for s in graph_specs(GraphConfig())}


def test_the_demo_hears_the_console_url(ros_context, executor):
    console = Node("sail_web_console", context=ros_context)  # stands in for web_console_node
    publisher = console.create_publisher(String, "~/url", LATCHED)
    publisher.publish(String(data="http://127.0.0.1:4242/"))
    listener = Node("demo_monitor", context=ros_context)
    executor.add_node(console)
    executor.add_node(listener)
    assert console_url(listener, executor, timeout_s=10.0) == "http://127.0.0.1:4242/"
