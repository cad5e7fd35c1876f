"""sail-experiment --engine ray --address on a two-node Ray cluster: a head and a second node, each in its own
network namespace with its own private address on a bridge (10.77.0.1 and 10.77.0.2), the command in the
head's namespace. Both nodes run runs, and every run equals the run of the local processes."""

from __future__ import annotations

from contextlib import ExitStack
import os
from pathlib import Path
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import pytest
from sail_bringup.experiment import main
from test_experiment_ray import GRID, RUNS, assert_same_run

VENV_BIN = Path(sys.executable).parent
SUBNET = "10.77.0"
PORT = 6380
TIMEOUT_S = 120.0


def sh(*args: str) -> None:
    subprocess.run(args, check=True, capture_output=True, text=True)


# Ray's token authentication (on by default) wants one token on every node and driver: this cluster's own
TOKEN = secrets.token_hex(32)


def ray_env() -> dict:
    """This process's environment for the cluster's commands, without what a local Ray of this process set."""
    env = {k: v for k, v in os.environ.items() if k not in ("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "RAY_ADDRESS")}
    return {**env, "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_TOKEN": TOKEN}


def wait_for(condition, what: str, timeout_s: float = TIMEOUT_S) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(what)
        time.sleep(0.2)


def namespace_pids(ns: str) -> list[int]:
    listed = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True).stdout
    return [int(p) for p in listed.split()]


def remove_namespace(ns: str) -> None:
    """Kill every process in ``ns`` (all of them this test's Ray) and delete it."""
    for pid in namespace_pids(ns):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    wait_for(lambda: not namespace_pids(ns), f"the processes of {ns} to end", 30.0)
    subprocess.run(["ip", "netns", "del", ns], capture_output=True)


class Hosts:
    """Two namespaces on one bridge: host i has address SUBNET.i on its veth's inner end."""

    def __init__(self, stack: ExitStack, tag: str, count: int):
        self.names = [f"sr{tag}h{i}" for i in range(1, count + 1)]
        bridge = f"sr{tag}br"
        sh("ip", "link", "add", bridge, "type", "bridge")
        stack.callback(subprocess.run, ["ip", "link", "del", bridge], capture_output=True)
        sh("ip", "link", "set", bridge, "up")
        for i, ns in enumerate(self.names, start=1):
            outer, inner = f"sr{tag}v{i}", f"sr{tag}p{i}"
            sh("ip", "netns", "add", ns)
            stack.callback(remove_namespace, ns)
            sh("ip", "link", "add", outer, "type", "veth", "peer", "name", inner)
            stack.callback(subprocess.run, ["ip", "link", "del", outer], capture_output=True)
            sh("ip", "link", "set", inner, "netns", ns)
            sh("ip", "link", "set", outer, "master", bridge, "up")
            sh("ip", "-n", ns, "addr", "add", f"{SUBNET}.{i}/24", "dev", inner)
            sh("ip", "-n", ns, "link", "set", inner, "up")
            sh("ip", "-n", ns, "link", "set", "lo", "up")

    def run(self, i: int, *command: str, **kwargs) -> subprocess.CompletedProcess:
        return subprocess.run(["ip", "netns", "exec", self.names[i - 1], *command], env=ray_env(),
                              capture_output=True, text=True, **kwargs)

    def start(self, i: int, *command: str, log: Path) -> subprocess.Popen:
        with open(log, "w") as out:
            return subprocess.Popen(["ip", "netns", "exec", self.names[i - 1], *command], env=ray_env(),
                                    stdout=out, stderr=subprocess.STDOUT)


WAIT_FOR_NODES = """
import sys, time, ray
ray.init(address=sys.argv[1])
deadline = time.monotonic() + float(sys.argv[3])
while len([n for n in ray.nodes() if n["Alive"]]) < int(sys.argv[2]):
    if time.monotonic() > deadline:
        sys.exit("nodes: " + repr([(n["NodeManagerAddress"], n["Alive"]) for n in ray.nodes()]))
    time.sleep(0.2)
"""


def start_node(stack: ExitStack, hosts: Hosts, i: int, temp: Path, *flags: str) -> None:
    """`ray start --block` as node i (one CPU), stopped at teardown (its namespace's removal kills the rest)."""
    node = hosts.start(i, str(VENV_BIN / "ray"), "start", "--block", f"--node-ip-address={SUBNET}.{i}",
                       "--num-cpus=1", "--disable-usage-stats", f"--temp-dir={temp / f'n{i}'}", *flags,
                       log=temp / f"node{i}.log")

    def stop():
        node.send_signal(signal.SIGTERM)
        try:
            node.wait(30)
        except subprocess.TimeoutExpired:
            node.kill()
            node.wait()

    stack.callback(stop)


@pytest.fixture(scope="module")
def cluster():
    """A Ray head (host 1) and a second node (host 2); yields (hosts, the head's address, the logs' folder)."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("needs root and iproute2 for network namespaces")
    with ExitStack() as stack:
        temp = Path(tempfile.mkdtemp(prefix="sr", dir="/tmp"))  # short: Ray's socket paths must stay short
        stack.callback(shutil.rmtree, temp, ignore_errors=True)
        hosts = Hosts(stack, str(os.getpid() % 10_000), 2)
        head = f"{SUBNET}.1:{PORT}"
        start_node(stack, hosts, 1, temp, "--head", f"--port={PORT}", "--include-dashboard=false")
        start_node(stack, hosts, 2, temp, f"--address={head}")
        waited = hosts.run(1, sys.executable, "-c", WAIT_FOR_NODES, head, "2", str(TIMEOUT_S),
                           timeout=TIMEOUT_S + 30)
        logs = "".join((temp / f"node{i}.log").read_text() for i in (1, 2))
        assert waited.returncode == 0, waited.stdout + waited.stderr + logs
        yield hosts, head, temp


def test_a_grid_spread_over_two_ray_nodes_equals_the_local_grid(cluster, tmp_path, capsys):
    hosts, head, _ = cluster
    started = time.monotonic()
    assert main([*GRID, "--jobs", "2", "--out", str(tmp_path / "local")]) == 0
    local_s = time.monotonic() - started
    capsys.readouterr()
    command = [str(VENV_BIN / "sail-experiment"), *GRID, "--engine", "ray", "--address", head,
               "--out", str(tmp_path / "cluster")]
    started = time.monotonic()
    done = hosts.run(1, *command, timeout=TIMEOUT_S * 3)
    cluster_s = time.monotonic() - started
    assert done.returncode == 0, done.stdout + done.stderr
    with capsys.disabled():  # the figure the README states: the same grid's wall time both ways
        print(f"\n[figure] grid of {len(RUNS)} runs: --jobs 2 {local_s:.1f} s (in this process), "
              f"two-node Ray cluster {cluster_s:.1f} s (a new command: its imports and Ray's join included)")
    for run in RUNS:
        assert f"{run} [trained]" in done.stdout
        assert_same_run(tmp_path / "local" / run, tmp_path / "cluster" / run)
    nodes = {line.rsplit("(node ", 1)[1].rstrip(")") for line in done.stdout.splitlines() if "[trained]" in line}
    assert nodes == {f"{SUBNET}.1", f"{SUBNET}.2"}, done.stdout
