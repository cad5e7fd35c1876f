"""``sail-warm``: compile every numba kernel the nodes run, once, into the numba cache they read.

Each node compiles its kernels before it listens (sim_node in its constructor, the others in the callback
of the world description, ``sail_common.description``), so that no frame waits for the compiler; with an
empty cache that takes seconds per node, a minute when a graph's processes all compile at once on a loaded
machine. Numba keeps a kernel's cache under the directory of its source file
(``$NUMBA_CACHE_DIR/<directory name>_<SHA-1 of the directory's path>/``, or ``__pycache__`` beside the file
when NUMBA_CACHE_DIR is unset) with an index that holds the source's content hash: the same code at another
path (a colcon install's site-packages, the venv's editable ``src/``) has a cache of its own, cold until
something compiles there, and an edited file compiles anew.

``sail-warm`` starts the nodes of ``WARMED`` in this one process, importing them as their executables do
(from PYTHONPATH: a sourced install's, else the venv's), on a context whose DDS discovers nothing beyond the
process (ROS_AUTOMATIC_DISCOVERY_RANGE=OFF): sim_node first, whose latched world description each other
node then takes, which runs its compile step; each node is destroyed once it has. Run it after
``colcon build`` (``make setup`` runs it for the venv) in the environment the nodes will run in: the same
NUMBA_CACHE_DIR, or none.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
import importlib
import inspect
import itertools
import os
from pathlib import Path
import sys
import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from sail_common.description import WorldListener

CHOICES_PREFIX = "one of: "  # how sail_common.params.ParamSpec.descriptor lists a parameter's choices


@dataclass(frozen=True)
class Warmed:
    """A node to start: executable ``executable`` of ``package`` (its module ``<package>.nodes.<executable>``)
    with ``parameters``, once for every combination of the choices of the parameters named in ``each``."""

    package: str
    executable: str
    namespace: str = ""
    parameters: Mapping[str, object] = field(default_factory=dict)
    each: tuple[str, ...] = ()

    @property
    def module(self) -> str:
        return f"{self.package}.nodes.{self.executable}"


# The nodes whose start compiles kernels, and the parameters that change which kernels they compile (kernels
# are typed by their arguments' types, not by the world's sizes: the default world compiles them for any).
# The first one publishes the world description.
WARMED = (
    Warmed("sail_sim", "sim_node", parameters={"mode": "lockstep", "lockstep_start_timeout": 3600.0}),  # no frame
    Warmed("sail_sim", "referee_node"),
    Warmed("sail_perception", "perception_node", namespace="teacher"),
    Warmed("sail_perception", "chart_ranger_node", namespace="teacher"),
    Warmed("sail_agent", "agent_node", each=("learner", "discretiser")),
    Warmed("sail_teleop", "autopilot_node", parameters={"takeover_boats": ["robot1", "robot2"]}),
    Warmed("sail_teleop", "person_node"),
)


def node_class(module_name: str) -> type:
    """The rclpy Node subclass that an executable's module defines."""
    module = importlib.import_module(module_name)
    classes = [obj for _, obj in inspect.getmembers(module, inspect.isclass)
               if issubclass(obj, Node) and obj is not Node and obj.__module__ == module.__name__]
    if len(classes) != 1:
        raise RuntimeError(f"{module_name} defines {len(classes)} Node classes; expected one")
    return classes[0]


def choices(node: Node, name: str) -> list[str]:
    """The choices of ``node``'s parameter ``name``, as its descriptor lists them."""
    for part in node.describe_parameter(name).additional_constraints.split("; "):
        if part.startswith(CHOICES_PREFIX):
            return part[len(CHOICES_PREFIX):].split(", ")
    raise ValueError(f"parameter {name} of {node.get_name()} lists no choices")


class Warmer:
    """Starts nodes on one context and executor and spins each until it has taken the world."""

    def __init__(self, context: Context, timeout_s: float):
        self.context = context
        self.executor = SingleThreadedExecutor(context=context)
        self.timeout_s = timeout_s

    def make(self, warmed: Warmed, parameters: Mapping[str, object]) -> Node:
        node = node_class(warmed.module)(context=self.context, namespace=warmed.namespace or None,
                                         parameter_overrides=[Parameter(k, value=v) for k, v in parameters.items()])
        self.executor.add_node(node)
        return node

    def drop(self, node: Node) -> None:
        self.executor.remove_node(node)
        node.destroy_node()

    def take_world(self, node: Node) -> None:
        """Spin until ``node`` has run its world description's callback (at once for a node without one)."""
        listener = getattr(node, "world", None)
        deadline = time.monotonic() + self.timeout_s
        while isinstance(listener, WorldListener) and listener.description is None:
            if time.monotonic() > deadline:
                raise TimeoutError(f"no world description within {self.timeout_s} s")
            self.executor.spin_once(timeout_sec=0.05)

    def variants(self, warmed: Warmed) -> Iterator[dict[str, object]]:
        """``warmed``'s parameters, once for each combination of the choices of its ``each``."""
        if not warmed.each:
            yield dict(warmed.parameters)
            return
        probe = self.make(warmed, warmed.parameters)
        try:
            options = [choices(probe, name) for name in warmed.each]
        finally:
            self.drop(probe)
        for combination in itertools.product(*options):
            yield {**warmed.parameters, **dict(zip(warmed.each, combination, strict=True))}

    def shutdown(self) -> None:
        for node in list(self.executor.get_nodes()):
            self.drop(node)
        self.executor.shutdown()


def _label(warmed: Warmed, parameters: Mapping[str, object]) -> str:
    chosen = " ".join(f"{k}={v}" for k, v in parameters.items() if k in warmed.each)
    return f"{warmed.executable}{' ' + chosen if chosen else ''}"


def warm(warmed=WARMED, timeout_s: float = 600.0, say: Callable[[str], None] = print) -> list[str]:
    """Start every node of ``warmed`` (the first publishes the world) until each has compiled its kernels;
    returns what failed, one line each (a package that is not installed is skipped)."""
    context = Context()
    rclpy.init(args=["--ros-args", "--log-level", "warn"], context=context)
    warmer = Warmer(context, timeout_s)
    failures, seen = [], set()
    try:
        for entry in warmed:
            try:
                package = importlib.import_module(entry.package)
            except ImportError:
                say(f"[warm] {entry.executable}: {entry.package} is not installed; skipped")
                continue
            if entry.package not in seen:
                seen.add(entry.package)
                say(f"[warm] {entry.package} from {Path(package.__file__).parent}")
            for parameters in warmer.variants(entry):
                label, start = _label(entry, parameters), time.monotonic()
                try:
                    node = warmer.make(entry, parameters)
                    warmer.take_world(node)
                    if entry is not warmed[0]:
                        warmer.drop(node)
                    say(f"[warm] {label}: {time.monotonic() - start:.1f} s")
                except Exception as exc:  # the others still warm; the failure is reported and counted
                    failures.append(f"{label}: {type(exc).__name__}: {exc}")
                    say(f"[warm] {failures[-1]}")
    finally:
        warmer.shutdown()
        rclpy.try_shutdown(context=context)
    return failures


def cache_location() -> str:
    """Where numba writes the caches of this process."""
    directory = os.environ.get("NUMBA_CACHE_DIR")
    return str(Path(directory).resolve()) if directory else "__pycache__ beside each module (NUMBA_CACHE_DIR unset)"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="sail-warm", description="Compile the nodes' numba kernels into the numba cache they read (run it "
        "after colcon build, in the environment the nodes run in: the same NUMBA_CACHE_DIR, or none).")
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds a node may take (default 600)")
    args = parser.parse_args(argv)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"  # read at rclpy.init: no traffic beyond this process
    start = time.monotonic()
    print(f"[warm] numba cache: {cache_location()}", flush=True)
    failures = warm(timeout_s=args.timeout, say=lambda line: print(line, flush=True))
    print(f"[warm] {'failed: ' + str(len(failures)) + ' nodes' if failures else 'done'} in "
          f"{time.monotonic() - start:.1f} s", flush=True)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
