"""The lockstep graph across hosts, as on the water: the boat's computer, a shore station, the teacher's laptop.

Three test hosts are network namespaces on one bridge (``tests/netns.py``): "boat" runs sim_node and the
three perception nodes, "shore" the agent, "teacher" the autopilot; each node process is started with
``ip netns exec <host>``. The graph is run and watched from a process of its own in the bridge's namespace,
the dock (``netns.call_in``: this test process may hold DDS participants of earlier tests). DDS
discovers over that subnet only (multicast on the bridge and every host as a static peer, UDP only: no
shared memory). The nodes other than the sim start first and the sim once the dock has seen them all:
their participants have found each other by then, so the pairs of a boat's state (perception and the
agent) are matched before the sim's start gate sees both of their ends, and frame 0 reaches the agent.
The graph runs in lockstep for FRAMES frames: the one-host graph test's checks (the teacher completes
rounds, the robots are released and move, no node counts an input fault), every host's link carried the
messages, and the agent's checkpoint at step FRAMES holds the partition (made of the states the graph's
perception computed) and the Q-table of the wire-exact headless trainer with the same seed, bit for bit
(the trainer is bit-exact with the graph on one host: ``tests/test_equivalence.py``).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
import os
from pathlib import Path
import time

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sail_agent.core import AgentConfig, SharedAgent
from sail_bringup.exp_config import ExperimentConfig, TrainerConfig
from sail_bringup.exp_loop import FrameLoop, make_autopilot
from sail_bringup.graph import NodeSpec, ProcessGraph
from sail_bringup.monitor import Monitor
from sail_bringup.scenario import GraphConfig, graph_specs
from sail_common.testing import DOMAIN_ID, spin_until
from sail_sim.core import World

from tests import netns
from tests.graph_helpers import AGENT, AUTOPILOT, SIM, STATE, FaultWatch, perception_node
from tests.netns import TestHosts
from tests.test_graph import BOATS, FRAMES, Watch

HOSTS = ("boat", "shore", "teacher")
HOST_OF = {"sim_node": "boat", "perception_node": "boat", "rudder_node": "boat", "agent_node": "shore",
           "autopilot_node": "teacher"}
START_TIMEOUT_S = 120.0  # the nodes' start (imports, their kernels compiled on a cold cache) and discovery
RUN_TIMEOUT_S = 400.0
CALL_TIMEOUT_S = 560.0  # within pytest's timeout of a test (600 s), so that the teardown runs
NODES = [SIM, AGENT, AUTOPILOT, *(perception_node(b) for b in BOATS)]


def graph_config(checkpoint: Path, frames: int) -> GraphConfig:
    """The one-host graph test's configuration, the checkpoint saved at step ``frames``. Timeouts above any
    process stall: a frame stepped without a boat would change the trajectory."""
    return replace(GraphConfig(), m=50, seed=3, checkpoint_path=str(checkpoint), checkpoint_interval_steps=frames,
                   measure_every_steps=1_000, lockstep_timeout_s=5.0,
                   agent_parameters=(("missing_boat_timeout_s", 5.0),))


def host_specs(cfg: GraphConfig) -> list[NodeSpec]:
    """The graph of ``cfg``; the sim waits for its whole graph up to START_TIMEOUT_S before frame 0."""
    return [replace(s, parameters={**s.parameters, "lockstep_start_timeout": START_TIMEOUT_S})
            if s.executable == "sim_node" else s for s in graph_specs(cfg)]


def headless_agent(cfg: GraphConfig, frames: int) -> SharedAgent:
    """The agent of the wire-exact headless trainer after ``frames`` frames of ``cfg``'s graph."""
    agent_cfg = replace(AgentConfig(), m=cfg.m, seed=cfg.seed, discretiser=cfg.discretiser,
                        teach_rounds=cfg.teach_rounds, anchor_steps=cfg.anchor_steps, total_steps=cfg.total_steps,
                        measure_every_steps=cfg.measure_every_steps)
    config = replace(ExperimentConfig(), agent=agent_cfg, trainer=replace(TrainerConfig(), wire_exact=True))
    course = config.make_course()
    t = config.trainer
    agent = SharedAgent(config.agent, t.boats, t.teacher_boats, STATE.size)
    FrameLoop(config, World(config.world, course, t.boats), agent, make_autopilot(config, course)).run(frames)
    return agent


class Dock:
    """An rclpy context of this process, which runs in the dock namespace (``netns.call_in``), with a probe
    node and the runner's Monitor on one executor; ``start`` runs a graph on the hosts, ``close`` stops it."""

    def __init__(self, hosts: TestHosts, install, log_dir: Path, domain_id: int, mode: str = "lockstep"):
        self.hosts, self.install, self.log_dir = hosts, install, log_dir
        self.env = {**install.env, **netns.dds_env(hosts)}
        os.environ.update(netns.dds_env(hosts))  # this process's own context: it listens from the dock
        self.graphs: list[ProcessGraph] = []
        self.context = Context()
        try:
            rclpy.init(context=self.context, domain_id=domain_id)
            self.executor = SingleThreadedExecutor(context=self.context)
            self.probe = Node("hosts_probe", context=self.context)
            self.monitor = Monitor(BOATS, "teacher", mode=mode, context=self.context)
            self.executor.add_node(self.probe)
            self.executor.add_node(self.monitor)
        except BaseException:
            self.close()
            raise

    def wrap(self, spec: NodeSpec) -> list[str]:
        return self.hosts.command(HOST_OF[spec.executable])

    def start(self, specs: list[NodeSpec]) -> None:
        """Every node but the sim, then (once the dock sees them all on the graph) the sim."""
        others = [s for s in specs if s.executable != "sim_node"]
        self._start(others, "others")
        spin_until(self.executor, lambda: self.alive() and len(self.graph_nodes()) >= len(others), START_TIMEOUT_S,
                   f"the {len(others)} nodes other than the sim on the graph")
        self._start([s for s in specs if s.executable == "sim_node"], "sim")

    def _start(self, specs: list[NodeSpec], name: str) -> None:
        prefixes = {s.package: self.install.install / s.package for s in specs}
        self.graphs.append(ProcessGraph(specs, self.log_dir / name, env=self.env, prefix_of=prefixes,
                                        wrap=self.wrap))

    def graph_nodes(self) -> set[tuple[str, str]]:
        own = {(n.get_name(), n.get_namespace()) for n in (self.probe, self.monitor)}
        return set(self.probe.get_node_names_and_namespaces()) - own

    def alive(self) -> bool:
        dead = [label for g in self.graphs for label in g.dead()]
        assert not dead, f"node processes ended: {dead}"
        return True

    def spin_until(self, predicate, timeout_s: float, what: str) -> None:
        spin_until(self.executor, lambda: self.alive() and predicate(), timeout_s, what)

    def close(self) -> None:
        for graph in reversed(self.graphs):
            graph.stop()
        executor = getattr(self, "executor", None)
        if executor is not None:
            executor.shutdown()
        for node in (getattr(self, "probe", None), getattr(self, "monitor", None)):
            if node is not None:
                node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.context.destroy()


@contextmanager
def docked(hosts: TestHosts, install, log_dir: Path, domain_id: int, mode: str = "lockstep") -> Iterator[Dock]:
    made = Dock(hosts, install, log_dir, domain_id, mode)
    try:
        yield made
    finally:
        made.close()


@contextmanager
def three_hosts() -> Iterator[TestHosts]:
    """The three test hosts; at the end, whatever happened, every process in them killed, every namespace
    and link removed."""
    reason = netns.available()
    if reason:
        pytest.skip(reason)
    hosts = TestHosts(f"sailgh{os.getpid()}", HOSTS)
    try:
        yield hosts
    finally:
        hosts.remove()


def in_dock(hosts: TestHosts, fn, *args):
    """``fn(hosts, *args)`` in a fresh process in the dock."""
    return netns.call_in(hosts.dock, fn, hosts, *args, timeout_s=CALL_TIMEOUT_S)


@pytest.mark.slow
def test_the_graph_across_three_hosts_learns_what_it_learns_on_one(colcon_install, tmp_path):
    checkpoint = tmp_path / "agent.npz"
    cfg = graph_config(checkpoint, FRAMES)
    reference = headless_agent(cfg, FRAMES)
    with three_hosts() as hosts:
        elapsed_s, (steps, generators, q) = in_dock(hosts, run_and_check, colcon_install, tmp_path / "logs",
                                                    DOMAIN_ID, cfg, checkpoint)
    assert steps == FRAMES
    np.testing.assert_array_equal(generators, reference.discretiser.generators)
    assert np.count_nonzero(reference.q) > 0
    np.testing.assert_array_equal(q, reference.q)
    print(f"\n{FRAMES} lockstep frames on three hosts: {FRAMES / elapsed_s:.0f} frames/s "
          f"({elapsed_s:.0f} s from the first node's start)")


def run_and_check(hosts: TestHosts, install, log_dir: Path, domain_id: int, cfg: GraphConfig,
                  checkpoint: Path) -> tuple[float, tuple[int, np.ndarray, np.ndarray]]:
    """In the dock: run ``cfg``'s graph on the hosts to its checkpoint at step FRAMES and check what the graph
    showed; the seconds it took and the checkpoint's step count, generators and Q-table (read at once: the
    agent saves again when it stops)."""
    with docked(hosts, install, log_dir, domain_id) as dock:
        watch = Watch(dock.probe, dock.monitor)
        faults = FaultWatch(dock.probe, NODES)
        bytes_before = {h: hosts.link_bytes(h) for h in HOSTS}
        started = time.monotonic()
        dock.start(host_specs(cfg))
        dock.spin_until(lambda: checkpoint.is_file(), RUN_TIMEOUT_S, f"the checkpoint at step {FRAMES}")
        elapsed_s = time.monotonic() - started
        agent = SharedAgent.load(checkpoint)
        dock.spin_until(lambda: dock.monitor.frame >= FRAMES and watch.agent_faults.messages
                        and watch.sim_faults.messages and set(faults.latest) == set(NODES), 30.0,
                        "the monitor and the fault topics")
        watch.check()
        for name in NODES:
            assert faults.counts(name) == {}, name
        # Every host's messages crossed its link (more than a hundred bytes a frame).
        for host in HOSTS:
            assert hosts.link_bytes(host) - bytes_before[host] > 100 * FRAMES, host
    return elapsed_s, (agent.step_count, agent.discretiser.generators, agent.q)
