"""The node graph across hosts against the same graph on one: lockstep frames/s and realtime latency.

The standard graph (3 boats, m = 100), one process per node from the venv's executables, twice in the
same run:

- one host: every process on this machine's loopback (LOCALHOST discovery; Fast DDS's defaults, so
  shared memory between the processes);
- three hosts: the same processes in three network namespaces on one bridge (``tests/netns.py``): "boat"
  runs the sim and the perception nodes, "shore" the agent, "teacher" the autopilot; discovery on the
  bridge's subnet with static peers, UDPv4 only, so that every message between hosts crosses a link.

Both start the nodes other than the sim first and the sim once the probe sees them all. Lockstep:
frames/s from the ``/clock`` stamps over ``--frames`` frames after ``--warmup``. Realtime (``--seconds``):
the latency from ``/robot1/odom`` arriving at the probe to the ``/robot1/cmd_vel`` answering that frame
arriving there (p50, p99), and the frames the sim stepped without robot1's answer. On three hosts the graph
is run and watched from a process of its own in the bridge's namespace (``netns.call_in``). Each figure is
printed with its ratio three hosts / one host. Needs root (network namespaces); skipped otherwise.

Run: NUMBA_CACHE_DIR=build/numba_cache .venv/bin/python bench/bench_graph_hosts.py [--frames 2000 --seconds 30]
"""

from __future__ import annotations

import argparse
from contextlib import ExitStack
from dataclasses import replace
import os
from pathlib import Path
import sys
import time

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from sail_common.domain import claim_domain  # noqa: E402 - pure Python, before rclpy reads the environment

DOMAIN_ID = claim_domain()
os.environ.setdefault("ROS_LOG_DIR", str(REPO / "build" / "ros_log"))

from bench_graph import realtime_specs  # noqa: E402 - after the environment above
from graph_probe import FrameTimes, GraphCounts  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sail_bringup.graph import NodeSpec, ProcessGraph  # noqa: E402
from sail_bringup.scenario import GraphConfig, graph_specs  # noqa: E402
from sail_common.testing import spin_until  # noqa: E402

from tests import netns  # noqa: E402

HOSTS = ("boat", "shore", "teacher")
HOST_OF = {"sim_node": "boat", "perception_node": "boat", "agent_node": "shore", "autopilot_node": "teacher"}
START_TIMEOUT_S = 180.0


class Run:
    """A graph's processes (on the hosts, or on this machine) and the probes, on one executor."""

    def __init__(self, stack: ExitStack, specs: list[NodeSpec], log_dir: Path, hosts: netns.TestHosts | None):
        env, wrap = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN_ID)}, None  # whatever domain was claimed since
        if hosts is not None:  # this process runs in the dock (netns.call_in)
            os.environ.update(netns.dds_env(hosts))
            env.update(netns.dds_env(hosts))

            def wrap(spec: NodeSpec) -> list[str]:
                return hosts.command(HOST_OF[spec.executable])
        self.context = Context()
        rclpy.init(context=self.context, domain_id=DOMAIN_ID)
        stack.callback(rclpy.try_shutdown, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        stack.callback(self.executor.shutdown)
        self.counts = GraphCounts(context=self.context)
        self.frames = FrameTimes(context=self.context)
        for node in (self.counts, self.frames):
            self.executor.add_node(node)
            stack.callback(node.destroy_node)
        self.graphs: list[ProcessGraph] = []
        others = [s for s in specs if s.executable != "sim_node"]
        self._start(stack, others, log_dir / "others", env, wrap)
        self.wait(lambda: len(self.counts.get_node_names()) >= len(others) + 2, START_TIMEOUT_S, "the nodes")
        self._start(stack, [s for s in specs if s.executable == "sim_node"], log_dir / "sim", env, wrap)

    def _start(self, stack: ExitStack, specs: list[NodeSpec], log_dir: Path, env: dict, wrap) -> None:
        graph = ProcessGraph(specs, log_dir, env=env, wrap=wrap)
        stack.callback(graph.stop)
        self.graphs.append(graph)

    def wait(self, predicate, timeout_s: float, what: str) -> None:
        def alive_and_done() -> bool:
            dead = [label for g in self.graphs for label in g.dead()]
            if dead:
                raise RuntimeError(f"node processes ended: {dead}")
            return predicate()

        spin_until(self.executor, alive_and_done, timeout_s, what)


def lockstep_fps(run: Run, warmup: int, frames: int) -> float:
    run.wait(lambda: run.frames.frame >= warmup, START_TIMEOUT_S, f"{warmup} warm-up frames")
    first, start = run.frames.frame, time.perf_counter()
    run.wait(lambda: run.frames.frame >= first + frames, 900.0, f"{frames} frames")
    return (run.frames.frame - first) / (time.perf_counter() - start)


def realtime_latency(run: Run, seconds: float) -> dict[str, float]:
    run.wait(lambda: run.frames.commands > 80 and run.counts.sim, START_TIMEOUT_S, "robot1's commands")
    unanswered = run.counts.sim.get("unanswered_frames:robot1", 0)
    run.frames.record()
    end = time.monotonic() + seconds
    run.wait(lambda: time.monotonic() >= end, seconds + 60.0, f"{seconds} s of realtime")
    run.frames.stop()
    latencies_ms = 1e3 * np.array(run.frames.latencies_s)
    return {"p50": float(np.percentile(latencies_ms, 50)), "p99": float(np.percentile(latencies_ms, 99)),
            "unanswered": run.counts.sim.get("unanswered_frames:robot1", 0) - unanswered,
            "frames": run.frames.frame - run.frames.frames[0][0]}


def figure(mode: str, hosts: netns.TestHosts | None, args: argparse.Namespace, log_dir: Path):
    """The lockstep frames/s or the realtime latency of the graph, on the hosts (run in their dock) or here."""
    cfg = GraphConfig(lockstep_timeout_s=10.0)
    if mode == "realtime":
        specs = realtime_specs(cfg)
    else:
        specs = [replace(s, parameters={**s.parameters, "lockstep_start_timeout": START_TIMEOUT_S})
                 if s.executable == "sim_node" else s for s in graph_specs(cfg)]
    with ExitStack() as stack:
        run = Run(stack, specs, log_dir, hosts)
        if mode == "lockstep":
            return lockstep_fps(run, args.warmup, args.frames)
        return realtime_latency(run, args.seconds)


def measure(where: str, args: argparse.Namespace, logs: Path) -> dict[str, object]:
    """Both figures of one placement: ``where`` is "one host" or "three hosts"."""
    results: dict[str, object] = {}
    for mode in ("lockstep", "realtime"):
        log_dir = logs / where.replace(" ", "_") / mode
        if where == "one host":
            results[mode] = figure(mode, None, args, log_dir)
            continue
        hosts = netns.TestHosts(f"sailbh{os.getpid()}", HOSTS)
        try:
            results[mode] = netns.call_in(hosts.dock, figure, mode, hosts, args, log_dir, timeout_s=1800.0)
        finally:
            hosts.remove()
    return results


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=2000, help="lockstep frames measured (default %(default)s)")
    parser.add_argument("--warmup", type=int, default=300, help="lockstep frames before measuring")
    parser.add_argument("--seconds", type=float, default=30.0, help="realtime measured (default %(default)s)")
    parser.add_argument("--logs", type=Path, default=REPO / "build" / "bench_graph_hosts_logs")
    args = parser.parse_args(argv)
    reason = netns.available()
    if reason:
        print(f"[bench_graph_hosts] skipped: {reason}")
        return 0
    print(f"[bench_graph_hosts] 3 boats, m = {GraphConfig().m}, domain {DOMAIN_ID}, "
          f"load average {os.getloadavg()[0]:.2f}")
    one = measure("one host", args, args.logs)
    three = measure("three hosts", args, args.logs)
    fps_one, fps_three = one["lockstep"], three["lockstep"]
    print(f"lockstep, one process per node: one host {fps_one:.0f} frames/s, three hosts {fps_three:.0f} frames/s "
          f"over {args.frames} frames: ratio {fps_three / fps_one:.2f}")
    for where, r in (("one host", one["realtime"]), ("three hosts", three["realtime"])):
        print(f"realtime {where}, {args.seconds:.0f} s: /robot1/odom -> /robot1/cmd_vel at the probe p50 "
              f"{r['p50']:.1f} ms, p99 {r['p99']:.1f} ms; frames stepped without robot1's answer: "
              f"{r['unanswered']} of {r['frames']}")
    a, b = one["realtime"], three["realtime"]
    print(f"realtime latency ratio three hosts / one host: p50 {b['p50'] / a['p50']:.2f}, "
          f"p99 {b['p99'] / a['p99']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
