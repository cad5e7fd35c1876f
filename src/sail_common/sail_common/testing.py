"""Test fixtures and helpers for every test of the workspace: ``from sail_common.testing import *`` in a
``conftest.py`` (each package's ``test/conftest.py`` and the integration tests' ``tests/conftest.py``).

- Every pytest process takes a ROS domain of its own (a lock file per domain id),
  so concurrent test runs on this machine never hear each other; discovery stays
  on localhost and ROS logs go to build/ros_log.
- ``ros_context``: an isolated rclpy Context per test, shut down even on failure; every node
  made during the test is destroyed at teardown, before the context shuts down.
- ``executor``: a SingleThreadedExecutor on that context.
- ``launch``: starts node executables as subprocesses on the test's domain, each in
  its own process group, and kills every group on teardown.
- ``busy_loops``: the test quiet, and beside 3 processes spinning on the CPU.
- ``compiled_kernels()``: the types each numba kernel of the workspace has been compiled for.
- ``spin_until(...)``, ``wait_for_count(...)``, ``MessageCollector``: wait on graph
  counts and on messages with a timeout, never on fixed sleeps.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
import weakref

import pytest

from sail_common.domain import claim_domain

# Every pytest process takes a domain of its own, whatever ROS_DOMAIN_ID the caller set.
DOMAIN_ID = claim_domain(respect_environment=False)
os.environ.setdefault("ROS_LOG_DIR", str(Path.cwd() / "build" / "ros_log"))
os.environ.setdefault("NUMBA_CACHE_DIR", str(Path.cwd() / "build" / "numba_cache"))
Path(os.environ["ROS_LOG_DIR"]).mkdir(parents=True, exist_ok=True)

import rclpy  # noqa: E402 - after the environment above, which rclpy reads at init
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402


def ros_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """The environment for a node subprocess on this test run's domain."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(DOMAIN_ID)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    env.update(extra or {})
    return env


@pytest.fixture
def ros_context(monkeypatch: pytest.MonkeyPatch) -> Iterator[Context]:
    """An rclpy Context of the test's own, initialised on the run's domain; its nodes die with it.

    Every node made while the test runs records itself, so that each is destroyed at teardown
    before the context shuts down: a node left to the garbage collector keeps its DDS participant
    alive into later tests.
    """
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    nodes: weakref.WeakSet[Node] = weakref.WeakSet()
    node_init = Node.__init__

    def tracked_init(self: Node, *args, **kwargs) -> None:
        node_init(self, *args, **kwargs)
        nodes.add(self)

    monkeypatch.setattr(Node, "__init__", tracked_init)
    try:
        yield context
    finally:
        for node in list(nodes):
            node.destroy_node()  # idempotent: a node the test destroyed itself is a no-op here
        rclpy.try_shutdown(context=context)
        context.destroy()


@pytest.fixture
def executor(ros_context: Context) -> Iterator[SingleThreadedExecutor]:
    """A single-threaded executor on the test's context."""
    ex = SingleThreadedExecutor(context=ros_context)
    try:
        yield ex
    finally:
        for node in list(ex.get_nodes()):
            ex.remove_node(node)
        ex.shutdown()


def spin_until(
    executor: SingleThreadedExecutor,
    predicate: Callable[[], bool],
    timeout_s: float,
    what: str | Callable[[], str] = "condition",
) -> None:
    """Spin ``executor`` until ``predicate()`` holds; fail the test after ``timeout_s``, saying ``what`` was
    waited for (a callable is asked at the failure: it can say what was seen instead)."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout_s} s waiting for {what() if callable(what) else what}")
        executor.spin_once(timeout_sec=0.05)


def wait_for_count(
    executor: SingleThreadedExecutor,
    count: Callable[[], int],
    at_least: int,
    timeout_s: float = 10.0,
    what: str = "graph count",
) -> None:
    """Wait until ``count()`` (a publisher or subscription count) reaches ``at_least``."""
    spin_until(executor, lambda: count() >= at_least, timeout_s, f"{what} >= {at_least}")


class MessageCollector:
    """Subscribes to a topic and keeps every message received, in order."""

    def __init__(self, node: Node, msg_type, topic: str, qos=10):
        self.messages: list = []
        self.subscription = node.create_subscription(msg_type, topic, self.messages.append, qos)

    def wait(self, executor: SingleThreadedExecutor, n: int, timeout_s: float = 10.0) -> list:
        """Spin until ``n`` messages have arrived; return them."""
        spin_until(
            executor,
            lambda: len(self.messages) >= n,
            timeout_s,
            f"{n} messages on {self.subscription.topic_name}",
        )
        return self.messages[:n]


def wait_for_messages(node, executor, msg_type, topic, n, timeout_s=10.0, qos=10) -> list:
    """Subscribe to ``topic`` and return the first ``n`` messages received."""
    collector = MessageCollector(node, msg_type, topic, qos)
    try:
        return collector.wait(executor, n, timeout_s)
    finally:
        node.destroy_subscription(collector.subscription)


class Launcher:
    """Starts node processes in process groups of their own; stops them all at teardown."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.processes: list[subprocess.Popen] = []

    def start(self, argv: list[str], name: str, env: dict[str, str] | None = None):
        """Start ``argv`` with its output in ``<log_dir>/<name>.log``."""
        log = open(self.log_dir / f"{name}.log", "wb")  # closed in stop_all
        proc = subprocess.Popen(
            argv,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env if env is not None else ros_env(),
            start_new_session=True,
        )
        proc.log_path = self.log_dir / f"{name}.log"  # type: ignore[attr-defined]
        proc.log_file = log  # type: ignore[attr-defined]
        self.processes.append(proc)
        return proc

    def log(self, proc) -> str:
        """What ``proc`` has printed so far."""
        return Path(proc.log_path).read_text(errors="replace")

    @staticmethod
    def stop(proc, sig=signal.SIGINT, timeout_s: float = 10.0) -> int:
        """Signal the process group, then SIGKILL it if it has not ended in time."""
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                pass
            try:
                proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                pass
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # whatever is left of the group
        except (ProcessLookupError, PermissionError):
            pass
        proc.wait()
        return proc.returncode

    def stop_all(self) -> None:
        """Stop every process started, newest first."""
        for proc in reversed(self.processes):
            self.stop(proc)
            proc.log_file.close()


@pytest.fixture
def launch(tmp_path: Path) -> Iterator[Launcher]:
    """Start node subprocesses; every process group is killed at teardown, even on failure."""
    launcher = Launcher(tmp_path)
    try:
        yield launcher
    finally:
        launcher.stop_all()


@pytest.fixture(params=[0, 3], ids=["quiet", "3-busy-loops"])
def busy_loops(request):
    """The test on a quiet machine, and beside ``request.param`` processes spinning on the CPU (killed after)."""
    loops = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(request.param)]
    try:
        yield len(loops)
    finally:
        for loop in loops:
            loop.kill()
            loop.wait()


__all__ = ["DOMAIN_ID", "busy_loops", "Launcher", "MessageCollector", "executor", "launch", "ros_context", "ros_env",
           "spin_until", "wait_for_count", "wait_for_messages"]


def compiled_kernels(package_prefix: str = "sail_") -> dict[str, frozenset]:
    """Every numba kernel of the modules loaded under ``package_prefix`` and the argument types it has been
    compiled (or loaded from the cache) for, by ``module.name``: a kernel typed anew while frames run waits
    its frame for numba."""
    import sys

    kernels = {}
    for module_name, module in list(sys.modules.items()):
        if not module_name.startswith(package_prefix) or module is None:
            continue
        for name, value in vars(module).items():
            # A numba dispatcher: its Python function and the signatures compiled (no numba import needed here).
            if hasattr(value, "py_func") and hasattr(value, "signatures") and value.__module__ == module_name:
                kernels[f"{module_name}.{name}"] = frozenset(value.signatures)
    return kernels
