"""Starts of the colcon install, one process per node. Warmed (the install's own numba cache, which its
``sail-warm`` compiled): every node of the lockstep graph listens within seconds and compiles nothing. Cold (an
empty numba cache): every node compiles its kernels before it listens, so the realtime sim gives up no frame at
its start and the lockstep graph times out on no answer while the kernels compile."""

from __future__ import annotations

from pathlib import Path
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sail_bringup.graph import NodeSpec, ProcessGraph
from sail_bringup.scenario import GraphConfig, graph_specs
from sail_common.testing import MessageCollector, spin_until
from sail_common.world import TOPIC as WORLD_TOPIC
from sail_sim.nodes.gates import world_nodes

from tests.graph_helpers import SIM, FaultWatch
from tests.test_graph_stamps import ClockProbe
from tests.workspace import NODE_NAMES

TIMEOUT_KEY = "cmd_vel:no answer within lockstep_timeout"
TARGET_LISTEN_S = 10.0  # each node of a warmed install, on a quiet machine
LISTEN_BOUND_S = 30.0  # what the test asserts: room for a loaded machine, half the cold start seen on one


def qualified_name(spec: NodeSpec) -> str:
    return f"{spec.namespace.rstrip('/')}/{spec.name or NODE_NAMES[spec.executable]}".replace("//", "/")


def cache_files(cache: Path) -> dict[str, int]:
    """Every file of a numba cache and its modification time (ns)."""
    return {str(p.relative_to(cache)): p.stat().st_mtime_ns for p in cache.rglob("*") if p.is_file()}


def listen_times(probe: Node, executor, graph: ProcessGraph, specs: list[NodeSpec], start_s: float,
                 timeout_s: float) -> dict[str, float]:
    """The seconds from ``start_s`` until each node of ``specs`` listens: the sim once its world description is
    out (its kernels compiled), the others once they have their frame endpoints (``world_nodes``)."""
    names = {qualified_name(s) for s in specs}
    sim = next(qualified_name(s) for s in specs if s.executable == "sim_node")
    seen: dict[str, float] = {}

    def poll() -> bool:
        now = time.monotonic() - start_s
        if sim not in seen and probe.count_publishers(WORLD_TOPIC) > 0:
            seen[sim] = now
        for name, up in world_nodes(probe).items():
            if up and name in names:
                seen.setdefault(name, now)
        return len(seen) == len(names) or bool(graph.dead())

    spin_until(executor, poll, timeout_s, lambda: f"every node listening (listening: {sorted(seen)})")
    assert not graph.dead(), {label: graph.log_text(label)[-2000:] for label in graph.dead()}
    return seen


def test_a_warmed_install_listens_within_seconds_and_compiles_nothing(colcon_install, ros_context, executor,
                                                                      tmp_path):
    probe = Node("warm_probe", context=ros_context)
    executor.add_node(probe)
    prefix_of = {p: colcon_install.install / p for p in ("sail_sim", "sail_perception", "sail_agent", "sail_teleop")}
    specs = graph_specs(GraphConfig(m=30, lockstep_timeout_s=2.0))
    before = cache_files(colcon_install.numba_cache)
    assert before, "sail-warm wrote no numba cache"
    start = time.monotonic()
    graph = ProcessGraph(specs, tmp_path, env=colcon_install.env, prefix_of=prefix_of)
    try:
        seen = listen_times(probe, executor, graph, specs, start, 120.0)
        print(f"\n[warm start] seconds from spawn until each node listens (target {TARGET_LISTEN_S} s each): "
              + ", ".join(f"{name} {t:.1f}" for name, t in sorted(seen.items(), key=lambda item: item[1])))
        assert max(seen.values()) <= LISTEN_BOUND_S, seen
        assert cache_files(colcon_install.numba_cache) == before  # no node compiled a kernel
    finally:
        codes = graph.stop()
        executor.remove_node(probe)
        probe.destroy_node()
    assert set(codes.values()) == {0}, codes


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
    specs = graph_specs(GraphConfig(m=30, lockstep_timeout_s=2.0))
    start = time.monotonic()
    lockstep = ProcessGraph(specs, tmp_path / "ls",
                            env={**colcon_install.env, "NUMBA_CACHE_DIR": str(tmp_path / "cache_ls")},
                            prefix_of=prefix_of)
    try:
        seen = listen_times(probe, executor, lockstep, specs, start, 300.0)
        print("\n[cold start] seconds from spawn until each node listens: "
              + ", ".join(f"{name} {t:.1f}" for name, t in sorted(seen.items(), key=lambda item: item[1])))
        spin_until(executor, lambda: not lockstep.dead() and clock.frame >= 200, 300.0,
                   "200 lockstep frames")
        timeouts = {k: n for k, n in faults.counts(SIM).items() if k.endswith(TIMEOUT_KEY)}
        assert timeouts == {}, timeouts
    finally:
        lockstep.stop()
        executor.remove_node(probe)
        probe.destroy_node()
