"""The lockstep graph across hosts, as on the water: the boat's computer, a shore station, the teacher's laptop.

Three test hosts are network namespaces on one bridge (10.78.0.0/24): "boat" runs sim_node and the three
perception nodes, "shore" the agent, "teacher" the autopilot; each node process is started with
``ip netns exec <host>``. The bridge lives in a fourth namespace, the dock, where this test process
takes part in the graph from the bridge's own address. DDS discovers over that subnet only (multicast on
the bridge, UDP only: no shared memory across hosts), and only inside the namespaces. The graph runs in
lockstep for FRAMES frames: the teacher completes rounds, the robots are released and move, no node
counts an input fault, and the agent's Q-table is the one the same graph on one host learns with the
same seed, frame for frame.
"""

from __future__ import annotations

from collections.abc import Iterator
import ctypes
from dataclasses import replace
import os
from pathlib import Path
import subprocess
import time

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sail_agent.core import SharedAgent
from sail_bringup.graph import NodeSpec, ProcessGraph
from sail_bringup.monitor import Monitor
from sail_bringup.scenario import GraphConfig, graph_specs
from sail_common.testing import DOMAIN_ID, spin_until

from tests.graph_helpers import AGENT, AUTOPILOT, SIM, FaultWatch, perception_node
from tests.test_graph import BOATS, FRAMES, Watch

SUBNET = "10.78.0"
HOST_ADDRESSES = {"boat": 1, "shore": 2, "teacher": 3}  # the last byte of each host's address
DOCK_ADDRESS = 4  # the bridge's own, where this test process listens
HOST_OF = {"sim_node": "boat", "perception_node": "boat", "agent_node": "shore", "autopilot_node": "teacher"}
CLONE_NEWNET = 0x40000000
# Wider discovery, inside the namespaces only; UDP only, so that every message crosses the bridge.
HOST_DDS_ENV = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
RUN_TIMEOUT_S = 600.0


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


class Hosts:
    """The namespaces of one test: the dock with the bridge, and one per host with a veth (``eth0``) into it.
    Their names carry this process's id; ``remove`` deletes them all (and with them the veths)."""

    def __init__(self):
        self.tag = f"sailhosts-{os.getpid()}"
        self.made: list[str] = []
        self.dock = f"{self.tag}-dock"
        try:
            self._add(self.dock)
            ip("-n", self.dock, "link", "add", "br0", "type", "bridge")
            ip("-n", self.dock, "addr", "add", f"{SUBNET}.{DOCK_ADDRESS}/24", "dev", "br0")
            ip("-n", self.dock, "link", "set", "br0", "up")
            for host, last in HOST_ADDRESSES.items():
                ns = self.ns(host)
                self._add(ns)
                ip("link", "add", "eth0", "netns", ns, "type", "veth", "peer", "name", host, "netns", self.dock)
                ip("-n", self.dock, "link", "set", host, "master", "br0", "up")
                ip("-n", ns, "addr", "add", f"{SUBNET}.{last}/24", "dev", "eth0")
                ip("-n", ns, "link", "set", "eth0", "up")
        except BaseException:
            self.remove()
            raise

    def _add(self, ns: str) -> None:
        ip("netns", "add", ns)
        self.made.append(ns)
        ip("-n", ns, "link", "set", "lo", "up")  # DDS needs loopback up, even when it talks over the veth

    def ns(self, host: str) -> str:
        return f"{self.tag}-{host}"

    def wrap(self, spec: NodeSpec) -> list[str]:
        """The command that runs ``spec``'s node on its host."""
        return ["ip", "netns", "exec", self.ns(HOST_OF[spec.executable])]

    def link_bytes(self, host: str) -> int:
        """Bytes the host's veth has sent and received."""
        stats = Path("/sys/class/net/eth0/statistics")
        out = subprocess.run(["ip", "netns", "exec", self.ns(host), "cat", str(stats / "rx_bytes"),
                              str(stats / "tx_bytes")], check=True, capture_output=True, text=True).stdout
        return sum(int(n) for n in out.split())

    def remove(self) -> None:
        for ns in reversed(self.made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self.made.clear()


class InNamespace:
    """This thread in a network namespace (sockets and threads made meanwhile stay in it), and back."""

    def __init__(self, ns: str):
        self._libc = ctypes.CDLL(None, use_errno=True)
        self._home = os.open("/proc/thread-self/ns/net", os.O_RDONLY)
        target = os.open(f"/run/netns/{ns}", os.O_RDONLY)
        try:
            self._setns(target)
        finally:
            os.close(target)

    def _setns(self, fd: int) -> None:
        if self._libc.setns(fd, CLONE_NEWNET) != 0:
            errno = ctypes.get_errno()
            raise OSError(errno, os.strerror(errno))

    def leave(self) -> None:
        self._setns(self._home)
        os.close(self._home)


def graph_config(checkpoint: Path, frames: int) -> GraphConfig:
    """The one-host graph test's configuration; the checkpoint saved at step ``frames``."""
    return replace(GraphConfig(), m=50, seed=3, checkpoint_path=str(checkpoint), checkpoint_interval_steps=frames,
                   measure_every_steps=1_000, lockstep_timeout_s=5.0,
                   agent_parameters=(("missing_boat_timeout_s", 5.0),))


def prefixes(specs: list[NodeSpec], colcon_install) -> dict[str, Path]:
    return {s.package: colcon_install.install / s.package for s in specs}


def saved_q(graph: ProcessGraph, checkpoint: Path, frames: int, timeout_s: float) -> np.ndarray:
    """The Q-table of the agent's checkpoint at step ``frames`` (the next one is ``frames`` steps later)."""
    deadline = time.monotonic() + timeout_s
    while not checkpoint.is_file():
        assert not graph.dead(), f"node processes ended: {graph.dead()}"
        if time.monotonic() > deadline:
            pytest.fail(f"no checkpoint at step {frames} within {timeout_s} s")
        time.sleep(0.2)  # polling the file: the only way to see it from outside DDS
    agent = SharedAgent.load(checkpoint)
    assert agent.step_count == frames
    return agent.q.copy()


@pytest.fixture
def hosts() -> Iterator[Hosts]:
    made = Hosts()
    try:
        yield made
    finally:
        made.remove()


@pytest.mark.slow
def test_the_graph_across_three_hosts_learns_what_it_learns_on_one(colcon_install, hosts, tmp_path, monkeypatch):
    # The same graph on one host first, for its Q-table at step FRAMES.
    local_checkpoint = tmp_path / "one_host.npz"
    specs = graph_specs(graph_config(local_checkpoint, FRAMES))
    graph = ProcessGraph(specs, tmp_path / "one_host_logs", env=colcon_install.env,
                         prefix_of=prefixes(specs, colcon_install))
    try:
        started = time.monotonic()
        q_one_host = saved_q(graph, local_checkpoint, FRAMES, RUN_TIMEOUT_S)
        one_host_s = time.monotonic() - started
    finally:
        graph.stop()

    checkpoint = tmp_path / "hosts.npz"
    specs = graph_specs(graph_config(checkpoint, FRAMES))
    for name, value in HOST_DDS_ENV.items():
        monkeypatch.setenv(name, value)
    run_across_hosts(hosts, specs, colcon_install, checkpoint, tmp_path, q_one_host, one_host_s)


def run_across_hosts(hosts, specs, colcon_install, checkpoint, tmp_path, q_one_host, one_host_s) -> None:
    env = {**colcon_install.env, **HOST_DDS_ENV}
    inside = InNamespace(hosts.dock)
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    executor = SingleThreadedExecutor(context=context)
    probe = Node("hosts_probe", context=context)
    monitor = Monitor(BOATS, "teacher", context=context)
    nodes = [probe, monitor]
    graph = None
    try:
        executor.add_node(probe)
        executor.add_node(monitor)
        watch = Watch(probe, monitor)
        faults = FaultWatch(probe, [SIM, AGENT, AUTOPILOT, *(perception_node(b) for b in BOATS)])
        bytes_before = {h: hosts.link_bytes(h) for h in HOST_ADDRESSES}
        graph = ProcessGraph(specs, tmp_path / "hosts_logs", env=env, prefix_of=prefixes(specs, colcon_install),
                             wrap=hosts.wrap)
        started = time.monotonic()

        def alive() -> bool:
            assert not graph.dead(), f"node processes ended: {graph.dead()}"
            return True

        spin_until(executor, lambda: alive() and checkpoint.is_file(), RUN_TIMEOUT_S, f"{FRAMES} frames")
        hosts_s = time.monotonic() - started
        agent = SharedAgent.load(checkpoint)
        assert agent.step_count == FRAMES
        spin_until(executor, lambda: monitor.frame >= FRAMES and watch.agent_faults.messages
                   and watch.sim_faults.messages, 30.0, "the monitor and the fault topics")
        watch.check()
        for name in faults.latest:
            assert faults.counts(name) == {}, name
        assert set(faults.latest) == {SIM, AGENT, AUTOPILOT, *(perception_node(b) for b in BOATS)}
        # Every host's messages crossed its veth.
        assert all(hosts.link_bytes(h) > bytes_before[h] + 1_000_000 for h in HOST_ADDRESSES)
        assert np.count_nonzero(agent.q) > 0
        np.testing.assert_array_equal(agent.q, q_one_host)
        print(f"{FRAMES} frames: one host {one_host_s:.0f} s, three hosts {hosts_s:.0f} s")
    finally:
        if graph is not None:
            graph.stop()
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        context.destroy()
        inside.leave()
