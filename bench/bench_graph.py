"""Benchmark of the whole node graph: lockstep frames/s, realtime deadlines and latency, pairing by stamp.

The standard graph of ``sail_bringup.scenario`` (sim_node, a perception_node per boat, agent_node,
autopilot_node as the teacher; 3 boats, m = 100):

1. Lockstep, in one process (``InProcessGraph``, one EventsExecutor): frames/s over ``--frames``
   frames after ``--warmup`` frames, read off the sim's own frame count. Target >= 754 frames/s
   (its rate before frames carried stamps; 19x real time).
2. Lockstep, one process per node (``ProcessGraph`` from the venv's executables, what ``ros2 run``
   runs): frames/s from the ``/clock`` stamps this process receives.
3. Realtime (every node's ``mode`` = realtime), one process per node by default, for ``--seconds``
   (default 300). Deadlines are counted where they are decided, by the sim (its ``/diagnostics``):
   frames it stepped more than a period (25 ms) behind its 40 Hz schedule or gave up (target 0),
   and per boat the frames it stepped without that boat's answer (the controller's missed
   deadlines). This process also stamps each ``/clock`` arrival: arrival gaps above two periods.
   End-to-end latency: wall time from ``/robot1/odom`` arriving here to the ``/robot1/cmd_vel``
   stamped with that odom's frame arriving here (it passes perception and the agent); p50 and p99.
   Reference, in the same run: ``bench/realtime_reference.py``, a process that only sleeps to
   each 40 Hz slot, alongside the graph; what it misses, this machine denies any process.

Every part also reports the pairing by stamp, from the nodes' own counts over the measured window:
frames the agent found mispaired (``frame:mispaired`` on its ``~/input_faults``: 0 by construction),
parts that reached the agent after it had stepped their frame (``late``), frames it stepped without
a boat, and the answers the sim dropped as late (for a frame already stepped) or for a frame it
never published (its ``/diagnostics``).

Run: NUMBA_CACHE_DIR=build/numba_cache .venv/bin/python bench/bench_graph.py [--seconds 20 --frames 1000]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import time

REPO = Path(__file__).resolve().parents[1]
FRAME_RATE_HZ = 40.0  # the default world's frame rate
PERIOD_S = 1.0 / FRAME_RATE_HZ  # its frame period: the realtime deadline
TARGET_INPROCESS_FPS = 754.0  # the in-process graph's rate before its frames carried stamps: kept
TARGET_MULTIPROCESS_FPS = 300.0

from sail_common.domain import claim_domain  # noqa: E402 - pure Python, before rclpy reads the environment

DOMAIN_ID = claim_domain()
os.environ.setdefault("ROS_LOG_DIR", str(REPO / "build" / "ros_log"))
os.environ.setdefault("NUMBA_CACHE_DIR", str(REPO / "build" / "numba_cache"))

from graph_probe import FrameTimes, GraphCounts, count_of  # noqa: E402 - after the environment above
from hop_table import format_table, hop_rows  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from realtime_stalls import stall_figures, stall_line  # noqa: E402
from sail_bringup.graph import InProcessGraph, NodeSpec, ProcessGraph  # noqa: E402
from sail_bringup.launch_file import LaunchReader, package_share  # noqa: E402
from sail_bringup.scenario import LAUNCH_FILES, GraphConfig, graph_specs, launch_arguments  # noqa: E402
from sail_common.clock import frame_stamp, stamp_ns  # noqa: E402
from sail_common.hops import ENV as HOPS_ENV  # noqa: E402
from sail_common.hops import read_hops  # noqa: E402
from sail_common.testing import spin_until  # noqa: E402

SIM_LATE_ANSWERS = "late_answers:"  # per boat: answers for a frame the sim had already stepped
SIM_UNKNOWN_ANSWERS = "unknown_answers:"  # per boat: answers for a frame the sim never published


def specs_of(cfg: GraphConfig, shared_perception: bool = False) -> list[NodeSpec]:
    """The standard graph; with ``shared_perception`` one perception_node for every boat (the launch file's
    ``shared_perception:=true``) instead of one per boat."""
    if not shared_perception:
        return graph_specs(cfg)
    launch = package_share("sail_bringup") / "launch" / LAUNCH_FILES[cfg.teacher]
    return LaunchReader(package_share).specs(launch, {**launch_arguments(cfg), "shared_perception": True})


def realtime_specs(cfg: GraphConfig, shared_perception: bool = False) -> list[NodeSpec]:
    """The standard graph with every node in realtime mode (the autopilot still teaches)."""
    return [replace(s, parameters={**s.parameters, "mode": "realtime"}) if "mode" in s.parameters else s
            for s in specs_of(cfg, shared_perception)]


def pairing_figures(before: dict[str, dict[str, int]], after: dict[str, dict[str, int]]) -> dict[str, int]:
    """The pairing counts of the agent and the sim between two snapshots ({'sim': ..., 'agent': ...})."""
    def grown(source: str) -> dict[str, int]:
        return {k: v - before[source].get(k, 0) for k, v in after[source].items()}

    agent, sim = grown("agent"), grown("sim")
    return {
        "mispaired": agent.get("frame:mispaired", 0),
        "agent_late_parts": count_of(agent, suffix=":late"),
        "agent_duplicate_parts": count_of(agent, suffix=":duplicate"),
        "frames_without_a_boat": count_of(agent, prefix="frame:went on without"),
        "sim_late_answers": count_of(sim, prefix=SIM_LATE_ANSWERS),
        "sim_unknown_answers": count_of(sim, prefix=SIM_UNKNOWN_ANSWERS),
    }


def pairing_line(p: dict[str, int]) -> str:
    return (f"mispaired frames {p['mispaired']} (must be 0); parts the agent got after stepping their frame "
            f"{p['agent_late_parts']}, duplicates {p['agent_duplicate_parts']}; frames it stepped without a boat "
            f"{p['frames_without_a_boat']}; answers the sim dropped: late {p['sim_late_answers']}, for an unknown "
            f"frame {p['sim_unknown_answers']}")


class Run:
    """A graph (in this process or one process per node) with the benchmark's own probes beside it."""

    def __init__(self, specs: list[NodeSpec], log_dir: Path | None, frame_times: bool, hops: Path | None = None,
                 prefix: tuple[str, ...] = ()):
        """``prefix``: a command each node process runs under (``chrt -f N``: realtime priority)."""
        self.context = Context()
        rclpy.init(context=self.context)
        self.graph = self.processes = None
        if log_dir is None:
            self.graph = InProcessGraph(specs, self.context)
            self.executor = self.graph.executor
        else:
            self.executor = EventsExecutor(context=self.context)
            env = {**os.environ, HOPS_ENV: str(hops)} if hops is not None else None
            wrap = (lambda _spec: list(prefix)) if prefix else None
            self.processes = ProcessGraph(specs, log_dir, env=env, wrap=wrap)  # the sim first; the others wait
        self.counts = GraphCounts(context=self.context)
        self.frames = FrameTimes(context=self.context) if frame_times else None
        self.probes = [n for n in (self.counts, self.frames) if n is not None]
        for node in self.probes:
            self.executor.add_node(node)

    def wait(self, predicate, timeout_s: float, what: str) -> None:
        """Spin until ``predicate()``; a node process that ended fails the run at once."""
        def alive_and_done() -> bool:
            dead = self.processes.dead() if self.processes is not None else []
            if dead:
                raise RuntimeError(f"node processes ended: {dead} (logs in {self.processes.log_dir})")
            return predicate()

        spin_until(self.executor, alive_and_done, timeout_s, what)

    def snapshot(self) -> dict[str, dict[str, int]]:
        """The agent's counts now and the sim's from a report made after this call."""
        reports = self.counts.sim_reports
        self.wait(lambda: self.counts.sim_reports > reports, 10.0, "a fresh report of the sim")
        return {"sim": dict(self.counts.sim), "agent": dict(self.counts.agent)}

    def close(self) -> None:
        if self.processes is not None:
            self.processes.stop()
        for node in self.probes:
            self.executor.remove_node(node)
            node.destroy_node()
        if self.graph is not None:
            self.graph.destroy()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


def lockstep(cfg: GraphConfig, warmup: int, frames: int, log_dir: Path | None,
             shared_perception: bool = False) -> tuple[float, dict[str, int], list]:
    """(frames/s, pairing figures, hop rows) of the lockstep graph, in this process (``log_dir`` None; no hop
    rows) or one per node (each node logs its events of each frame: ``hop_table``)."""
    hops = None
    if log_dir is not None:
        hops = log_dir / "hops"
        shutil.rmtree(hops, ignore_errors=True)
    run = Run(specs_of(cfg, shared_perception), log_dir, frame_times=log_dir is not None, hops=hops)
    try:
        if run.graph is not None:
            sim = run.graph.nodes["sim_node"]

            def frame() -> int:
                return sim.world.frame
        else:
            def frame() -> int:
                return run.frames.frame
        run.wait(lambda: frame() >= warmup, 180.0, f"{warmup} warm-up frames")
        before = run.snapshot()
        start_frame, start = frame(), time.perf_counter()
        run.wait(lambda: frame() >= start_frame + frames, 600.0, f"{frames} frames")
        end_frame = frame()
        fps = (end_frame - start_frame) / (time.perf_counter() - start)
        pairing = pairing_figures(before, run.snapshot())
    finally:
        run.close()  # the nodes flush their hop logs as they stop
    if hops is None:
        return fps, pairing, []
    stamps = {stamp_ns(frame_stamp(k, FRAME_RATE_HZ)) for k in range(start_frame, end_frame)}
    return fps, pairing, hop_rows(read_hops(hops), list(cfg.boats), cfg.teacher_boat, stamps)


def priority_prefix(priority: int) -> tuple[str, ...]:
    """The command that runs a process at SCHED_FIFO ``priority`` (none for 0: the default scheduling)."""
    return ("chrt", "-f", str(priority)) if priority else ()


def busy_loops(n: int) -> list[subprocess.Popen]:
    """``n`` processes that each keep a core busy (a Python loop, the default scheduling): a load to run beside."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def realtime(cfg: GraphConfig, seconds: float, log_dir: Path | None, shared_perception: bool = False,
             priority: int = 0, load: int = 0) -> dict:
    """Deadlines, arrivals and latency of ``seconds`` of realtime, with the reference loop alongside (and
    ``load`` busy loops beside both)."""
    loops = busy_loops(load)
    try:
        return _realtime(cfg, seconds, log_dir, shared_perception, priority)
    finally:
        for proc in loops:
            proc.kill()
            proc.wait()


def _realtime(cfg: GraphConfig, seconds: float, log_dir: Path | None, shared_perception: bool,
              priority: int) -> dict:
    hops = None
    if log_dir is not None:
        hops = log_dir / "hops"
        shutil.rmtree(hops, ignore_errors=True)
    prefix = priority_prefix(priority)  # the graph's processes and the reference alike
    run = Run(realtime_specs(cfg, shared_perception), log_dir, frame_times=True, hops=hops, prefix=prefix)
    obs = run.frames
    try:
        # Warm-up: every node up and the agent answering robot1 (its commands arrive).
        run.wait(lambda: obs.commands > 80 and run.counts.sim, 180.0, "the agent's commands for robot1")
        before = run.snapshot()
        reference = subprocess.Popen([*prefix, sys.executable, str(REPO / "bench" / "realtime_reference.py"),
                                      "--seconds", str(seconds)], stdout=subprocess.PIPE, text=True)
        obs.record()
        end = time.monotonic() + seconds
        run.wait(lambda: time.monotonic() >= end, seconds + 60.0, f"{seconds} s of realtime")
        obs.stop()
        after = run.snapshot()
        reference_result = json.loads(reference.communicate(timeout=60.0)[0])
    finally:
        run.close()
    result = arrival_figures(obs)
    result["sim"] = {k: v - before["sim"].get(k, 0) for k, v in after["sim"].items()}
    result["pairing"] = pairing_figures(before, after)
    result["reference"] = reference_result
    if hops is not None:  # the robots' misses counted as the reference counts its own (realtime_stalls)
        stamps = [stamp_ns(frame_stamp(k, FRAME_RATE_HZ)) for k in range(obs.frames[0][0], obs.frames[-1][0])]
        events = read_hops(hops)
        result["stalls"] = {b: stall_figures(events, b, reference_result["missed"], stamps, round(PERIOD_S * 1e9))
                            for b in cfg.boats if b != cfg.teacher_boat}
    return result


def arrival_figures(obs: FrameTimes) -> dict:
    """What this process saw of the recorded window: /clock arrivals and the latency of robot1's answers."""
    frames = np.array([f for f, _ in obs.frames], dtype=np.int64)
    arrivals = np.array([t for _, t in obs.frames])
    gaps = np.diff(arrivals)
    latencies_ms = np.array(obs.latencies_s) * 1e3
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
        "unpaired": obs.unpaired,
    }


def print_realtime(r: dict, seconds: float, where: str) -> bool:
    """Print the realtime figures; True when the sim met every deadline."""
    sim, ref = r["sim"], r["reference"]
    sim_missed = sim["realtime_late_frames"] + sim["realtime_given_up_frames"]
    # Misses per frame against the reference's misses per slot (both windows are about --seconds).
    floor = max(ref["missed_deadline"], 1) / ref["slots"] * sim["frames"]
    print(f"realtime reference (a process that only sleeps to each 40 Hz slot, same run): "
          f"{ref['missed_deadline']} of {ref['slots']} slots missed their 25 ms deadline (max lateness "
          f"{ref['max_lateness_ms']:.1f} ms): no process here can do better")
    unanswered = ", ".join(f"{k.split(':', 1)[1]} {v}" for k, v in sim.items() if k.startswith("unanswered"))
    print(f"realtime {where}, {seconds:.0f} s: the sim missed the 25 ms deadline of {sim_missed} of {sim['frames']} "
          f"frames (target 0; {sim['realtime_given_up_frames']} of them given up, never stepped); ratio per frame "
          f"to the reference {sim_missed / floor:.2f}; frames stepped without the controller's answer (its missed "
          f"deadlines): {unanswered}; ratio per frame robot1 to the reference "
          f"{sim['unanswered_frames:robot1'] / floor:.2f}")
    print(f"realtime {where}, arrivals of /clock here: {r['frames']} frames ({r['received']} received, best "
          f"effort); gaps > 50 ms: {r['gaps_over_two_periods']} (max {r['max_gap_ms']:.1f} ms); sim time "
          f"behind wall time at the end: {r['sim_time_lost_ms']:.1f} ms")
    print(f"realtime latency /robot1/odom -> /robot1/cmd_vel of that frame: p50 {r['latency_p50_ms']:.2f} ms, p99 "
          f"{r['latency_p99_ms']:.2f} ms, max {r['latency_max_ms']:.2f} ms over {r['latency_samples']} frames "
          f"({r['unpaired']} commands whose odom did not arrive here); the frame period is 25 ms: "
          f"p99 ratio {r['latency_p99_ms'] / (PERIOD_S * 1e3):.2f}")
    print(f"realtime {where}, pairing: {pairing_line(r['pairing'])}")
    for boat, figures in r.get("stalls", {}).items():
        print(f"realtime {where}, stalls: {stall_line(boat, figures)}")
    return sim_missed == 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=4000, help="lockstep frames measured (default %(default)s)")
    parser.add_argument("--warmup", type=int, default=500, help="lockstep frames before measuring")
    parser.add_argument("--seconds", type=float, default=300.0, help="the realtime run (default %(default)s)")
    parser.add_argument("--realtime-inprocess", action="store_true",
                        help="realtime with every node in this process (default: one process per node)")
    parser.add_argument("--skip", choices=("inprocess", "processes", "realtime"), action="append", default=[],
                        help="leave out a part (repeatable)")
    parser.add_argument("--shared-perception", action="store_true",
                        help="one perception_node for every boat (default: one per boat, each its own process)")
    parser.add_argument("--realtime-priority", type=int, default=0,
                        help="realtime part: every node process and the reference at this SCHED_FIFO priority "
                             "(chrt -f; 0 = the default scheduling, the default)")
    parser.add_argument("--load", type=int, default=0,
                        help="realtime part: this many busy loops (one core each) beside the graph and the reference")
    parser.add_argument("--logs", type=Path, default=REPO / "build" / "bench_graph_logs")
    args = parser.parse_args(argv)
    # lockstep_timeout also bounds the sim's wait for the answers to a frame: generous on a busy machine.
    cfg = GraphConfig(lockstep_timeout_s=10.0)
    print(f"[bench_graph] 3 boats, m = {cfg.m}, domain {DOMAIN_ID}, load average {os.getloadavg()[0]:.2f}")
    ok = True
    if "inprocess" not in args.skip:
        fps, pairing, _ = lockstep(cfg, args.warmup, args.frames, None)
        ok &= fps >= TARGET_INPROCESS_FPS and pairing["mispaired"] == 0
        print(f"lockstep in-process:   {fps:7.0f} frames/s over {args.frames} frames = {fps * PERIOD_S:5.1f}x "
              f"real time; target {TARGET_INPROCESS_FPS:.0f} frames/s: ratio {fps / TARGET_INPROCESS_FPS:.2f}")
        print(f"lockstep in-process, pairing: {pairing_line(pairing)}")
    if "processes" not in args.skip:
        fps, pairing, hops = lockstep(cfg, args.warmup, args.frames, args.logs / "lockstep", args.shared_perception)
        ok &= fps >= TARGET_MULTIPROCESS_FPS and pairing["mispaired"] == 0
        perception = "one perception process for every boat" if args.shared_perception else "a perception per boat"
        print(f"lockstep multi-process ({perception}):{fps:7.0f} frames/s over {args.frames} frames = "
              f"{fps * PERIOD_S:5.1f}x real time; target {TARGET_MULTIPROCESS_FPS:.0f} frames/s: ratio "
              f"{fps / TARGET_MULTIPROCESS_FPS:.2f}")
        print(f"lockstep multi-process, pairing: {pairing_line(pairing)}")
        print(f"lockstep multi-process, where a frame's time goes (each node's monotonic clock, same frames):\n"
              f"{format_table(hops)}")
    if "realtime" not in args.skip:
        where = "in-process" if args.realtime_inprocess else "multi-process"
        where += f" (SCHED_FIFO {args.realtime_priority}, the reference too)" if args.realtime_priority else ""
        where += f" beside {args.load} busy loops" if args.load else ""
        r = realtime(cfg, args.seconds, None if args.realtime_inprocess else args.logs / "realtime",
                     args.shared_perception, args.realtime_priority, args.load)
        ok &= print_realtime(r, args.seconds, where) and r["pairing"]["mispaired"] == 0
    print(f"[bench_graph] load average at the end {os.getloadavg()[0]:.2f}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
