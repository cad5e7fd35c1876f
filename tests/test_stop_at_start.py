"""A stop signal at any moment of a node's start ends it within STOP_S: the colcon install's lockstep graph, one
process per node, each with an empty numba cache (a compile takes seconds), signalled all at once at a moment
of its start. Right after the spawn the interpreters start and the executables import their modules: Python's
own handling ends them (SIGTERM at once; SIGINT by KeyboardInterrupt, exit code 1 while the interpreter imports
its site module), except that Python loses a KeyboardInterrupt raised in its import lock's weakref callback
(it prints "Exception ignored"): before the node's package is imported (``sail_common.stop_early`` from then on)
such a process starts regardless, so right after the spawn a second signal is sent to any still running after
STOP_S, as a second Ctrl-C; once every node is on the graph the sim compiles in its
constructor and the others wait for its world; once the world is out they compile in its callback. From the
graph on, each ends cleanly: exit code 0, no traceback (``sail_common.runtime.run``)."""

from __future__ import annotations

import signal
import time

import pytest
from rclpy.node import Node
from sail_bringup.graph import ProcessGraph
from sail_bringup.scenario import GraphConfig, graph_specs
from sail_common.testing import spin_until
from sail_common.world import TOPIC as WORLD_TOPIC
from sail_sim.nodes.gates import world_nodes

from tests.test_cold_start import qualified_name

STOP_S = 5.0


def spawned(probe: Node, names: set[str]) -> bool:
    return True


def on_the_graph(probe: Node, names: set[str]) -> bool:
    """Every node made: the sim compiles in its constructor, the others wait for the world."""
    present = {f"{ns.rstrip('/')}/{name}" for name, ns in probe.get_node_names_and_namespaces()}
    return names <= present


def compiling(probe: Node, names: set[str]) -> bool:
    """The world is out and the other nodes have it: they compile in its callback."""
    return probe.count_publishers(WORLD_TOPIC) > 0 and on_the_graph(probe, names)


def ended(graph: ProcessGraph, timeout_s: float) -> dict[str, tuple[float, int]]:
    """Each process's seconds until it ended (within ``timeout_s``) and its exit code."""
    start = time.monotonic()
    codes: dict[str, tuple[float, int]] = {}
    while len(codes) < len(graph.processes) and time.monotonic() - start < timeout_s:
        for label, proc in graph.processes.items():
            if label not in codes and proc.poll() is not None:
                codes[label] = (time.monotonic() - start, proc.returncode)
        time.sleep(0.02)
    return codes


@pytest.mark.parametrize(("moment", "sig"), [(spawned, signal.SIGINT), (on_the_graph, signal.SIGINT),
                                             (compiling, signal.SIGINT), (compiling, signal.SIGTERM)],
                         ids=["spawned-SIGINT", "on-the-graph-SIGINT", "compiling-SIGINT", "compiling-SIGTERM"])
def test_a_stop_signal_ends_every_node_of_a_cold_start_within_seconds(moment, sig, colcon_install, ros_context,
                                                                        executor, tmp_path):
    probe = Node("stop_probe", context=ros_context)
    executor.add_node(probe)
    specs = graph_specs(GraphConfig(m=30, lockstep_timeout_s=2.0))
    names = {qualified_name(s) for s in specs}
    prefix_of = {p: colcon_install.install / p for p in ("sail_sim", "sail_perception", "sail_agent", "sail_teleop")}
    graph = ProcessGraph(specs, tmp_path, env={**colcon_install.env, "NUMBA_CACHE_DIR": str(tmp_path / "cache")},
                         prefix_of=prefix_of)
    try:
        spin_until(executor, lambda: moment(probe, names) or bool(graph.dead()), 120.0, moment.__name__)
        listening = sorted(name for name, up in world_nodes(probe).items() if up)
        for label in graph.processes:
            graph.kill(label, sig)
        codes = ended(graph, STOP_S)
        if moment is spawned:  # a second Ctrl-C for a process whose Python lost the first (module docstring)
            again = [label for label in graph.processes if label not in codes]
            for label in again:
                graph.kill(label, sig)
            codes.update({label: (STOP_S + t, code) for label, (t, code) in ended(graph, STOP_S).items()
                          if label in again})
        print(f"\n[stop at start] {moment.__name__}, {sig.name} (listening then: {listening}): "
              + ", ".join(f"{label} {t:.2f} s (exit {code})" for label, (t, code) in sorted(codes.items())))
    finally:
        graph.stop()
        executor.remove_node(probe)
        probe.destroy_node()
    assert set(codes) == set(graph.processes), f"still running after {STOP_S} s: {set(graph.processes) - set(codes)}"
    if moment is spawned:  # Python's own handling, or run()'s once it had taken over
        assert {code for _, code in codes.values()} <= {0, 1, -sig}, codes
    else:
        assert {code for _, code in codes.values()} == {0}, codes
        tracebacks = [label for label in graph.processes if "Traceback" in graph.log_text(label)]
        assert tracebacks == [], {label: graph.log_text(label)[-3000:] for label in tracebacks}
