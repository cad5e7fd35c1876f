"""Compose the sailing node graph: in one process (one executor) or one process per node.

A graph is a list of ``NodeSpec`` (package, executable, namespace, parameters). The same
list runs either way:

- ``InProcessGraph``: imports each executable's node class (the rclpy ``Node`` subclass that
  its ``<package>.nodes.<executable>`` module defines) and adds every node to one executor on
  one Context. The executor is rclpy's ``EventsExecutor`` (Jazzy's rclpy 7.1 ships it under
  ``rclpy.experimental``): it does not rebuild a wait set per callback, which makes the
  lockstep graph about 2.6x faster than the ``SingleThreadedExecutor`` (838 against 320
  frames/s measured here with 3 boats);
- ``ProcessGraph``: starts each executable, exactly what ``ros2 run PKG EXE`` runs
  (``<prefix>/lib/PKG/EXE``), with ``--ros-args`` remaps and a params file, each in its own
  process group, and stops them all (SIGINT, then SIGKILL) on ``stop()``. ``wrap`` puts a command
  before a node's own (``ip netns exec <host>``: each node on the host it runs on); the command
  must exec the node, so that the signals reach it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
import ctypes
from dataclasses import dataclass, field
import importlib
import inspect
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Any

from rclpy.context import Context
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
import yaml


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: what ``ros2 run package executable --ros-args ...`` starts."""

    package: str
    executable: str
    namespace: str = ""
    parameters: Mapping[str, Any] = field(default_factory=dict)
    remaps: tuple[tuple[str, str], ...] = ()  # (from, to) topic or service names
    name: str = ""  # the node's name, when not its own default

    @property
    def label(self) -> str:
        """A short unique name for logs: executable plus namespace."""
        return self.executable + (self.namespace.replace("/", "_") if self.namespace else "")

    def ros_args(self, params_file: Path | None) -> list[str]:
        """The ``--ros-args`` part of the command line."""
        args = ["--ros-args", *self.remap_args()]
        if params_file is not None:
            args += ["--params-file", str(params_file)]
        return args

    def remap_args(self, with_namespace: bool = True) -> list[str]:
        """``-r`` arguments: the namespace (``with_namespace``), the node name and the remaps."""
        args = []
        if self.namespace and with_namespace:
            args += ["-r", f"__ns:={self.namespace}"]
        if self.name:
            args += ["-r", f"__node:={self.name}"]
        for source, target in self.remaps:
            args += ["-r", f"{source}:={target}"]
        return args


def node_class(spec: NodeSpec) -> type[Node]:
    """The rclpy Node subclass defined by the executable's module."""
    module = importlib.import_module(f"{spec.package}.nodes.{spec.executable}")
    classes = [
        obj for _, obj in inspect.getmembers(module, inspect.isclass)
        if issubclass(obj, Node) and obj is not Node and obj.__module__ == module.__name__
    ]
    if len(classes) != 1:
        raise RuntimeError(f"{module.__name__} defines {len(classes)} Node classes; expected one")
    return classes[0]


def parameter_list(parameters: Mapping[str, Any]) -> list[Parameter]:
    """rclpy Parameters from plain values (lists of strings stay string arrays). rclpy types an empty list as a
    byte array; ``sail_common.params.declare`` takes it as the empty value of a list parameter
    (``check_empty_lists`` makes sure the node's value did become empty)."""
    return [Parameter(name, value=value) for name, value in parameters.items()]


def check_empty_lists(node: Node, spec: NodeSpec) -> None:
    """Refuse a spec whose empty-list parameter the node did not take in process (its value is not empty)."""
    for name, value in spec.parameters.items():
        if value != [] or not node.has_parameter(name):
            continue
        try:
            own = list(node.get_parameter(name).value or [])
        except ParameterUninitializedException:  # declared with its type and no value: empty
            own = []
        if own:
            raise ValueError(f"{spec.label}: {name} = [] was not taken by the node in one process (rclpy types an "
                             f"empty list as a byte array); its value is {own}")


class InProcessGraph:
    """Every node of the graph in this process, on one executor."""

    def __init__(self, specs: Iterable[NodeSpec], context: Context, executor: Executor | None = None):
        self.context = context
        self._own_executor = executor is None  # shut down with the graph
        self.executor = executor or EventsExecutor(context=context)
        self.nodes: dict[str, Node] = {}
        try:
            for spec in specs:
                cls = node_class(spec)
                remaps = spec.remap_args(with_namespace=False)
                node = cls(
                    context=context,
                    namespace=spec.namespace or None,
                    parameter_overrides=parameter_list(spec.parameters),
                    cli_args=["--ros-args", *remaps] if remaps else None,
                )
                self.nodes[spec.label] = node
                check_empty_lists(node, spec)
                self.executor.add_node(node)
        except BaseException:
            self.destroy()
            raise

    def spin_once(self, timeout_sec: float = 0.05) -> None:
        """Run one ready callback (or wait up to ``timeout_sec``)."""
        self.executor.spin_once(timeout_sec=timeout_sec)

    def destroy(self) -> None:
        """Call each node's ``on_shutdown`` (last messages, checkpoints), then destroy it."""
        for node in reversed(list(self.nodes.values())):
            on_shutdown = getattr(node, "on_shutdown", None)
            if on_shutdown is not None and self.context.ok():
                try:
                    on_shutdown()
                except Exception as exc:  # a failing hook must not keep the others from running
                    print(f"[graph] {node.get_name()}.on_shutdown failed: {exc}", file=sys.stderr)
            self.executor.remove_node(node)
            node.destroy_node()
        self.nodes.clear()
        if self._own_executor:
            self.executor.shutdown()


_PR_SET_PDEATHSIG = 1


def _end_with_parent() -> None:
    """In the child, before exec: SIGTERM when the runner dies, even by SIGKILL, so no node is orphaned."""
    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


def venv_prefix() -> Path:
    """Where ``make setup`` installed the packages' executables: ``<venv>/lib/<pkg>/<exe>``."""
    return Path(sys.prefix)


def package_prefix(package: str) -> Path:
    """The install prefix of ``package`` as ``ros2 run`` finds it: the ament index of the sourced workspace
    (``AMENT_PREFIX_PATH``), else the venv's (``make setup``)."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix

        return Path(get_package_prefix(package))
    except (ImportError, LookupError, OSError, ValueError, PackageNotFoundError):
        return venv_prefix()


class ProcessGraph:
    """Each node of the graph as its own process, started from an install prefix."""

    def __init__(
        self,
        specs: Iterable[NodeSpec],
        log_dir: Path,
        env: Mapping[str, str] | None = None,
        prefix_of: Mapping[str, Path] | None = None,
        wrap: Callable[[NodeSpec], Sequence[str]] | None = None,
    ):
        """``prefix_of[package]`` is the install prefix of a package (colcon: install/<pkg>); ``wrap(spec)``
        is the command that runs the node's command line (given after it), none by default."""
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ if env is None else env)
        self.env.setdefault("PYTHONUNBUFFERED", "1")
        self.processes: dict[str, subprocess.Popen] = {}
        self._logs = []
        self.specs = {spec.label: spec for spec in specs}
        self.prefix_of = dict(prefix_of or {})
        self.wrap = wrap
        try:
            for spec in self.specs.values():
                self.start(spec)
        except BaseException:
            self.stop()
            raise

    def executable(self, spec: NodeSpec) -> Path:
        """What ``ros2 run`` would run for ``spec``."""
        prefix = self.prefix_of.get(spec.package) or package_prefix(spec.package)
        path = Path(prefix) / "lib" / spec.package / spec.executable
        if not path.is_file():
            raise FileNotFoundError(f"no executable {path} (is the package built and installed?)")
        return path

    def start(self, spec: NodeSpec) -> subprocess.Popen:
        """Start (or restart) the node of ``spec``."""
        params_file = None
        if spec.parameters:
            params_file = self.log_dir / f"{spec.label}.params.yaml"
            params_file.write_text(yaml.safe_dump({"/**": {"ros__parameters": dict(spec.parameters)}}))
        log = open(self.log_dir / f"{spec.label}.log", "ab")  # closed in stop()
        self._logs.append(log)
        command = [str(self.executable(spec)), *spec.ros_args(params_file)]
        if self.wrap is not None:
            command = [*self.wrap(spec), *command]
        proc = subprocess.Popen(
            command,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=self.env,
            start_new_session=True,
            preexec_fn=_end_with_parent,
        )
        self.processes[spec.label] = proc
        return proc

    def log_text(self, label: str) -> str:
        """Everything the node ``label`` has printed so far."""
        return (self.log_dir / f"{label}.log").read_text(errors="replace")

    def dead(self) -> list[str]:
        """Labels of the node processes that have exited."""
        return [label for label, proc in self.processes.items() if proc.poll() is not None]

    def kill(self, label: str, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to one node's process group (fault injection, or a stop)."""
        proc = self.processes[label]
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        if sig == signal.SIGKILL:
            proc.wait()

    def stop(self, timeout_s: float = 10.0) -> dict[str, int]:
        """SIGINT every node, wait up to ``timeout_s``, SIGKILL what is left; return exit codes."""
        for proc in self.processes.values():
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout_s
        for proc in self.processes.values():
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        codes = {}
        for label, proc in self.processes.items():
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            codes[label] = proc.wait()
        for log in self._logs:
            log.close()
        self._logs.clear()
        return codes
