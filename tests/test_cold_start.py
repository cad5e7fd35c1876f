"""A cold start (an empty numba cache), one process per node from the colcon install: every node compiles
its kernels before it listens, so the realtime sim gives up no frame at its start and the lockstep graph
times out on no answer while the kernels compile."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sail_bringup.graph import NodeSpec, ProcessGraph
from sail_bringup.scenario import GraphConfig, graph_specs
from sail_common.testing import MessageCollector, spin_until

from tests.graph_helpers import SIM, FaultWatch
from tests.test_graph_stamps import ClockProbe

TIMEOUT_KEY = "cmd_vel:no answer within lockstep_timeout"


def stepping(reports) -> dict[str, int]:
    return {kv.key: int(kv.value) for kv in reports[-1].status[0].values if kv.value.lstrip("-").isdigit()} \
        if reports else {}


def test_a_cold_start_gives_up_no_frame_and_times_out_on_no_answer(colcon_install, ros_context, executor,
                                                                   tmp_path):
    probe = Node("cold_probe", context=ros_context)
    executor.add_node(probe)
    reports = MessageCollector(probe, DiagnosticArray, "/diagnostics").messages
    faults = FaultWatch(probe, [SIM])
    prefix_of = {p: colcon_install.install / p for p in ("sail_sim", "sail_perception", "sail_agent", "sail_teleop")}
    realtime = ProcessGraph([NodeSpec("sail_sim", "sim_node", parameters={"mode": "realtime"})], tmp_path / "rt",
                            env={**colcon_install.env, "NUMBA_CACHE_DIR": str(tmp_path / "cache_rt")},
                            prefix_of=prefix_of)
    try:
        spin_until(executor, lambda: stepping(reports).get("frames", 0) >= 40, 120.0, "40 realtime frames")
        assert stepping(reports)["realtime_given_up_frames"] == 0, stepping(reports)
    finally:
        realtime.stop()
    clock = ClockProbe(probe)  # the lockstep graph's own frames from here on
    cfg = GraphConfig(m=30, lockstep_timeout_s=2.0)
    lockstep = ProcessGraph(graph_specs(cfg), tmp_path / "ls",
                            env={**colcon_install.env, "NUMBA_CACHE_DIR": str(tmp_path / "cache_ls")},
                            prefix_of=prefix_of)
    try:
        spin_until(executor, lambda: not lockstep.dead() and clock.frame >= 200, 300.0,
                   "200 lockstep frames")
        timeouts = {k: n for k, n in faults.counts(SIM).items() if k.endswith(TIMEOUT_KEY)}
        assert timeouts == {}, timeouts
    finally:
        lockstep.stop()
        executor.remove_node(probe)
        probe.destroy_node()
