"""The human teacher's realtime graph from the colcon install, one process per node, the sim holding the world for
the teacher's first command (``hold_until_command``) and this test in the teacher's place: frame 0 goes out once the
graph's controllers and listeners are up, the world stays at frame 0 and gives up no frame until the teacher's first
command, then steps; on a quiet machine and beside 3 busy loops."""

from __future__ import annotations

from dataclasses import replace

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sail_bringup.graph import ProcessGraph
from sail_bringup.scenario import GraphConfig, graph_specs
from sail_common.qos import COMMAND, stream_qos
from sail_common.testing import MessageCollector, spin_until
from sail_sim.nodes.gates import world_nodes

from tests.test_cold_start import stepping

HELD = "teacher"


def test_realtime_frame_0_waits_for_the_graph_and_the_world_for_the_teachers_first_command(
        colcon_install, ros_context, executor, tmp_path, busy_loops):
    specs = [replace(s, parameters={**s.parameters, "hold_until_command": [HELD]}) if s.executable == "sim_node"
             else s for s in graph_specs(GraphConfig(teacher="keyboard", m=30)) if s.executable != "teleop_node"]
    probe = Node("teacher_probe", context=ros_context)
    executor.add_node(probe)
    reports = MessageCollector(probe, DiagnosticArray, "/diagnostics").messages
    odom = MessageCollector(probe, Odometry, f"/{HELD}/odom", stream_qos("realtime")).messages
    command = probe.create_publisher(TwistStamped, f"/{HELD}/cmd_vel", COMMAND)
    prefix_of = {p: colcon_install.install / p for p in ("sail_sim", "sail_perception", "sail_agent", "sail_teleop")}
    graph = ProcessGraph(specs, tmp_path, env=colcon_install.env, prefix_of=prefix_of)
    try:
        spin_until(executor, lambda: odom or bool(graph.dead()), 120.0, "frame 0")
        assert not graph.dead(), graph.dead()
        # The sim let frame 0 out once it saw every node up; this probe's view of the graph may lag behind it.
        spin_until(executor, lambda: not [name for name, up in world_nodes(probe).items() if not up], 30.0,
                   "this probe to see every node up")
        starting = [name for name, up in world_nodes(probe).items() if not up]
        out = len(reports)
        spin_until(executor, lambda: len(reports) >= out + 3, 30.0, "three reports with frame 0 out")
        held = [stepping(reports[: i + 1]) for i in range(out, len(reports))]
        assert starting == [] and len(odom) == 1, (starting, len(odom))
        assert all(s["frames"] == 0 and s["realtime_given_up_frames"] == 0 for s in held), held
        msg = TwistStamped()
        msg.header.stamp = odom[0].header.stamp
        command.publish(msg)
        spin_until(executor, lambda: stepping(reports).get("frames", 0) >= 80 or bool(graph.dead()), 60.0,
                   "80 frames after the teacher's first command")
        assert not graph.dead(), graph.dead()
        print(f"\n[realtime start] beside {busy_loops} busy loops: 0 frames given up before the teacher's first "
              f"command; {stepping(reports)['realtime_given_up_frames']} given up in the "
              f"{stepping(reports)['frames']} frames after it")
    finally:
        codes = graph.stop()
        executor.remove_node(probe)
        probe.destroy_node()
    assert set(codes.values()) == {0}, codes
