"""Benchmark of the whole node graph (issue 8): lockstep frames/s, and realtime deadlines and latency.

The standard graph of ``sail_bringup.scenario`` (sim_node, a perception_node per boat, agent_node,
autopilot_node as the teacher; 3 boats, m = 100):

1. Lockstep, in one process (``InProcessGraph``, one EventsExecutor): frames/s over ``--frames``
   frames after ``--warmup`` frames, read off the sim's own frame count. Target >= 400 frames/s
   (10x real time).
2. Lockstep, one process per node (``ProcessGraph`` from the venv's executables, what ``ros2 run``
   runs): frames/s from the ``/clock`` stamps this process receives.
3. Realtime (every node's ``mode`` = realtime), one process per node by default, for
   ``--realtime-seconds`` (default 300). Deadlines are counted where they are decided, by the sim
   (its ``/diagnostics``): frames it stepped more than a period (25 ms) behind its 40 Hz schedule
   or gave up (target 0), and per boat the frames it stepped before that boat's controller
   answered the previous one (the controller's missed deadlines). This process also stamps each
   ``/clock`` arrival: arrival gaps above two periods.
   End-to-end latency: wall time from ``/robot1/odom`` arriving here to ``/robot1/cmd_vel`` arriving
   here, the command answering that odom (it passes perception and the agent); p50 and p99.
   Reference, in the same run: ``bench/realtime_reference.py``, a process that only sleeps to
   each 40 Hz slot, alongside the graph; what it misses, this machine denies any process (this VM
   stalls processes for 25-250 ms now and then, idle or not).

Run: NUMBA_CACHE_DIR=build/numba_cache .venv/bin/python bench/bench_graph.py [--short]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import json
import os
from pathlib import Path
import subprocess
import sys
import time

REPO = Path(__file__).resolve().parents[1]
FRAME_RATE_HZ = 40.0
PERIOD_S = 1.0 / FRAME_RATE_HZ
TARGET_INPROCESS_FPS = 400.0
sys.path.insert(0, str(REPO))  # tests.graph_helpers

from sail_common.domain import claim_domain  # noqa: E402 - pure Python, before rclpy reads the environment

DOMAIN_ID = claim_domain()
os.environ.setdefault("ROS_LOG_DIR", str(REPO / "build" / "ros_log"))
os.environ.setdefault("NUMBA_CACHE_DIR", str(REPO / "build" / "numba_cache"))

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402 - after the environment above
from geometry_msgs.msg import Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sail_bringup.graph import InProcessGraph, NodeSpec  # noqa: E402
from sail_bringup.scenario import GraphConfig, graph_specs  # noqa: E402
from sail_common.clock import stamp_ns  # noqa: E402
from sail_common.qos import COMMAND, SENSOR  # noqa: E402

from tests.graph_helpers import AGENT, FaultWatch, start_sim_last  # noqa: E402


def realtime_specs(cfg: GraphConfig) -> list[NodeSpec]:
    """The standard graph with every node in realtime mode (the autopilot still teaches)."""
    return [replace(s, parameters={**s.parameters, "mode": "realtime"}) if "mode" in s.parameters else s
            for s in graph_specs(cfg)]


class Observer(Node):
    """Stamps /clock, /robot1/odom and /robot1/cmd_vel arrivals with the monotonic clock."""

    def __init__(self, robot: str = "robot1", **kwargs):
        super().__init__("bench_graph_observer", **kwargs)
        self.frames: list[tuple[int, float]] = []  # (frame, arrival)
        self.odom_arrivals: list[float] = []
        self.latencies_s: list[float] = []
        self.ambiguous = 0  # commands after more than one unanswered odom
        self.commands = 0
        self.unanswered: list[float] = []
        self.recording = False
        self.sim_counts: dict[str, int] = {}  # the sim's latest /diagnostics values
        self.create_subscription(Clock, "/clock", self._on_clock, SENSOR)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.create_subscription(Odometry, f"/{robot}/odom", self._on_odom, SENSOR)
        self.create_subscription(Twist, f"/{robot}/cmd_vel", self._on_cmd, COMMAND)

    @property
    def frame(self) -> int:
        return self.frames[-1][0] if self.frames else -1

    def _on_clock(self, msg: Clock) -> None:
        now = time.monotonic()
        frame = round(stamp_ns(msg.clock) * FRAME_RATE_HZ / 1e9)
        if not self.frames or frame > self.frames[-1][0]:
            if self.recording or not self.frames:
                self.frames.append((frame, now))
            else:
                self.frames[-1] = (frame, now)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith("sail_sim:"):
                self.sim_counts = {kv.key: int(kv.value) for kv in status.values}

    def _on_odom(self, msg: Odometry) -> None:
        self.unanswered.append(time.monotonic())

    def _on_cmd(self, msg: Twist) -> None:
        now = time.monotonic()
        self.commands += 1
        if not self.unanswered:
            return  # a command without a new frame (e.g. the agent's last one at shutdown)
        if self.recording:
            self.latencies_s.append(now - self.unanswered[-1])
            self.ambiguous += len(self.unanswered) > 1
        self.unanswered.clear()


def spin_until(executor, predicate, timeout_s: float, what: str, check=None) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout_s} s waiting for {what}")
        if check is not None:
            check()
        executor.spin_once(timeout_sec=0.05)


def lockstep_inprocess(cfg: GraphConfig, warmup: int, frames: int) -> float:
    context = Context()
    rclpy.init(context=context)
    graph = None
    try:
        graph = InProcessGraph(graph_specs(cfg), context)
        sim = graph.nodes["sim_node"]
        spin_until(graph.executor, lambda: sim.world.frame >= warmup, 120.0, f"{warmup} warm-up frames")
        start_frame, start = sim.world.frame, time.perf_counter()
        spin_until(graph.executor, lambda: sim.world.frame >= start_frame + frames, 600.0, f"{frames} frames")
        return (sim.world.frame - start_frame) / (time.perf_counter() - start)
    finally:
        if graph is not None:
            graph.destroy()
        rclpy.try_shutdown(context=context)


class ProcessRun:
    """A ProcessGraph from the venv's executables with an Observer in this process."""

    def __init__(self, specs: list[NodeSpec], log_dir: Path, cfg: GraphConfig):
        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = EventsExecutor(context=self.context)
        self.observer = Observer(context=self.context)
        self.agent_faults = FaultWatch(self.observer, [AGENT])
        self.executor.add_node(self.observer)
        # The sim last: see start_sim_last for the start-up race it avoids.
        self.graph = start_sim_last(specs, log_dir, self.observer, self.executor, cfg.boats, cfg.teacher_boat)

    def frames_without_a_boat(self) -> int:
        """Frames the agent stepped without some boat's messages (its ~/input_faults 'frame:' counts)."""
        return sum(v for k, v in self.agent_faults.counts(AGENT).items() if k.startswith("frame:"))

    def check(self) -> None:
        dead = self.graph.dead()
        if dead:
            raise RuntimeError(f"node processes ended: {dead} (logs in {self.graph.log_dir})")

    def spin_until(self, predicate, timeout_s: float, what: str) -> None:
        spin_until(self.executor, predicate, timeout_s, what, self.check)

    def close(self) -> None:
        self.graph.stop()
        self.executor.remove_node(self.observer)
        self.observer.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


def lockstep_processes(cfg: GraphConfig, warmup: int, frames: int, log_dir: Path) -> tuple[float, int]:
    """(frames/s, frames the agent stepped without a boat during the run)."""
    run = ProcessRun(graph_specs(cfg), log_dir, cfg)
    try:
        obs = run.observer
        run.spin_until(lambda: obs.frame >= warmup, 180.0, f"{warmup} warm-up frames")
        start_frame, start = obs.frame, time.perf_counter()
        run.spin_until(lambda: obs.frame >= start_frame + frames, 600.0, f"{frames} frames")
        fps = (obs.frame - start_frame) / (time.perf_counter() - start)
        return fps, run.frames_without_a_boat()
    finally:
        run.close()


def realtime(cfg: GraphConfig, seconds: float, log_dir: Path, inprocess: bool) -> dict:
    specs = realtime_specs(cfg)
    if inprocess:
        context = Context()
        rclpy.init(context=context)
        graph = InProcessGraph(specs, context)
        obs = Observer(context=context)
        graph.executor.add_node(obs)

        def wait(predicate, timeout_s, what):
            spin_until(graph.executor, predicate, timeout_s, what)

        def incomplete():
            return sum(v for k, v in graph.nodes["agent_node"].faults.counts.items() if k.startswith("frame:"))

        def close():
            graph.executor.remove_node(obs)
            obs.destroy_node()
            graph.destroy()
            rclpy.try_shutdown(context=context)
    else:
        run = ProcessRun(specs, log_dir, cfg)
        obs, wait, close, incomplete = run.observer, run.spin_until, run.close, run.frames_without_a_boat
    try:
        # Warm-up: every node up and the agent answering robot1 (its commands arrive).
        def fresh_sim_counts() -> dict[str, int]:
            reported = obs.sim_counts
            wait(lambda: obs.sim_counts is not reported, 5.0, "a fresh report of the sim")
            return obs.sim_counts

        wait(lambda: obs.commands > 80 and obs.sim_counts, 180.0, "the agent's commands for robot1")
        incomplete_before = incomplete()
        sim_before = fresh_sim_counts()
        reference = subprocess.Popen([sys.executable, str(REPO / "bench" / "realtime_reference.py"),
                                      "--seconds", str(seconds)], stdout=subprocess.PIPE, text=True)
        obs.frames.clear()
        obs.recording = True
        end = time.monotonic() + seconds
        wait(lambda: time.monotonic() >= end, seconds + 60.0, f"{seconds} s of realtime")
        obs.recording = False
        recorded, latencies_s = list(obs.frames), list(obs.latencies_s)
        incomplete_during = incomplete() - incomplete_before
        sim_during = {k: v - sim_before.get(k, 0) for k, v in fresh_sim_counts().items()}
        reference_result = json.loads(reference.communicate(timeout=60.0)[0])
    finally:
        close()
    frames = np.array([f for f, _ in recorded], dtype=np.int64)
    arrivals = np.array([t for _, t in recorded])
    gaps = np.diff(arrivals)
    latencies_ms = np.array(latencies_s) * 1e3
    span = frames[-1] - frames[0]
    return {
        "frames": int(span + 1),
        "received": int(len(frames)),
        "gaps_over_two_periods": int(np.count_nonzero(gaps > 2 * PERIOD_S)),
        "max_gap_ms": float(gaps.max() * 1e3),
        "sim_time_lost_ms": float((arrivals[-1] - arrivals[0] - span * PERIOD_S) * 1e3),
        "latency_p50_ms": float(np.percentile(latencies_ms, 50)),
        "latency_p99_ms": float(np.percentile(latencies_ms, 99)),
        "latency_max_ms": float(latencies_ms.max()),
        "latency_samples": int(len(latencies_ms)),
        "ambiguous": obs.ambiguous,
        "frames_without_a_boat": incomplete_during,
        "sim": sim_during,
        "reference": reference_result,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=4000, help="lockstep frames measured (default %(default)s)")
    parser.add_argument("--warmup", type=int, default=500, help="lockstep frames before measuring")
    parser.add_argument("--realtime-seconds", type=float, default=300.0, help="realtime run (default %(default)s)")
    parser.add_argument("--realtime-inprocess", action="store_true",
                        help="realtime with every node in this process (default: one process per node)")
    parser.add_argument("--short", action="store_true", help="a quick run: 1000 frames, 20 s of realtime")
    parser.add_argument("--skip", choices=("inprocess", "processes", "realtime"), action="append", default=[],
                        help="leave out a part (repeatable)")
    parser.add_argument("--logs", type=Path, default=REPO / "build" / "bench_graph_logs")
    args = parser.parse_args(argv)
    if args.short:
        args.frames, args.warmup, args.realtime_seconds = 1000, 200, 20.0
    # lockstep_timeout also bounds the sim's wait for its listeners before frame 0: generous on a busy machine.
    cfg = GraphConfig(lockstep_timeout_s=10.0)
    print(f"[bench_graph] 3 boats, m = {cfg.m}, domain {DOMAIN_ID}, load average {os.getloadavg()[0]:.2f}")
    ok = True
    if "inprocess" not in args.skip:
        fps = lockstep_inprocess(cfg, args.warmup, args.frames)
        ok &= fps >= TARGET_INPROCESS_FPS
        print(f"lockstep in-process:   {fps:7.0f} frames/s over {args.frames} frames = {fps / FRAME_RATE_HZ:5.1f}x "
              f"real time; target {TARGET_INPROCESS_FPS:.0f} frames/s: ratio {fps / TARGET_INPROCESS_FPS:.2f}")
    if "processes" not in args.skip:
        fps, incomplete = lockstep_processes(cfg, args.warmup, args.frames, args.logs / "lockstep")
        print(f"lockstep multi-process:{fps:7.0f} frames/s over {args.frames} frames = {fps / FRAME_RATE_HZ:5.1f}x "
              f"real time (no target); ratio to the in-process target {fps / TARGET_INPROCESS_FPS:.2f}; "
              f"frames the agent stepped without a boat: {incomplete}")
    if "realtime" not in args.skip:
        r = realtime(cfg, args.realtime_seconds, args.logs / "realtime", args.realtime_inprocess)
        sim, ref = r["sim"], r["reference"]
        sim_missed = sim["realtime_late_frames"] + sim["realtime_given_up_frames"]
        ok &= sim_missed == 0
        where = "in-process" if args.realtime_inprocess else "multi-process"
        # Misses per frame against the reference's misses per slot (both windows are about --realtime-seconds).
        floor = max(ref["missed_deadline"], 1) / ref["slots"] * sim["frames"]
        print(f"realtime reference (a process that only sleeps to each 40 Hz slot, same run): "
              f"{ref['missed_deadline']} of {ref['slots']} slots missed their 25 ms deadline (max lateness "
              f"{ref['max_lateness_ms']:.1f} ms): no process here can do better")
        unanswered = ", ".join(f"{k.split(':', 1)[1]} {v}" for k, v in sim.items() if k.startswith("unanswered"))
        print(f"realtime {where}, {args.realtime_seconds:.0f} s: the sim missed the 25 ms deadline of {sim_missed} "
              f"of {sim['frames']} frames (target 0; {sim['realtime_given_up_frames']} of them given up, never "
              f"stepped); ratio per frame to the reference "
              f"{sim_missed / floor:.2f}; frames stepped before the controller answered the previous one "
              f"(its missed deadlines): {unanswered}; ratio per frame robot1 to the reference "
              f"{sim['unanswered_frames:robot1'] / floor:.2f}")
        print(f"realtime {where}, arrivals of /clock here: {r['frames']} frames ({r['received']} received, best "
              f"effort); gaps > 50 ms: {r['gaps_over_two_periods']} (max {r['max_gap_ms']:.1f} ms); sim time "
              f"behind wall time at the end: {r['sim_time_lost_ms']:.1f} ms")
        print(f"realtime latency /robot1/odom -> /robot1/cmd_vel: p50 {r['latency_p50_ms']:.2f} ms, p99 "
              f"{r['latency_p99_ms']:.2f} ms, max {r['latency_max_ms']:.2f} ms over {r['latency_samples']} frames "
              f"({r['ambiguous']} commands after more than one unanswered odom); the frame period is 25 ms: "
              f"p99 ratio {r['latency_p99_ms'] / (PERIOD_S * 1e3):.2f}; frames the agent stepped without a boat: "
              f"{r['frames_without_a_boat']}")
    print(f"[bench_graph] load average at the end {os.getloadavg()[0]:.2f}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
