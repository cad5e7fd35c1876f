"""Benchmark of sail_perception: the core's cost per frame and perception_node's latency.

Core: ``NearnessFourier.state`` for 3 boats batched (the headless trainer's call) and for one
boat (the node's call), against two references computed in the same run on the same scans:
numpy's FFT (``np.fft.rfft`` of the nearness, vectorised over boats) and a plain per-boat
loop (``np.exp`` and one (360 x 35) matrix product per signal and boat). Best of several
repeats (the machine is shared: the best repeat is the least disturbed), median beside it.

Node: perception_node (lockstep QoS) and a driver node in one process and one executor; per
frame the driver publishes the wind, the target scan and last the boundary scan, and the
latency is the time from just before that last publish to the state's arrival in the
driver's callback (perf_counter across the executor: two DDS hops, the node's callbacks and
the executor's overhead). p50, p99 and max over ``--frames`` (10,000) frames after a warm-up,
in ``--latency-runs`` (3) runs; every run is printed, the least disturbed one counts.
The node's own handler cost (its callbacks called directly, publish included) is shown too.

Targets: core <= 10 us per boat batched; node p99 <= 2 ms. The trainer's budget for
this share is ~10 us per frame of 3 boats (reported, not enforced). Exits 1 on a missed target.

Run: NUMBA_CACHE_DIR=build/numba_cache .venv/bin/python bench/bench_perception.py [--frames 10000]
"""

from __future__ import annotations

import argparse
import array
import math
import os
from pathlib import Path
import statistics
import sys
import time

os.environ.setdefault("NUMBA_CACHE_DIR", str(Path(__file__).resolve().parents[1] / "build" / "numba_cache"))
from sail_common.domain import claim_domain  # noqa: E402 - a free ROS domain, discovery on localhost

claim_domain()

import numpy as np  # noqa: E402
from sail_perception.core import NearnessFourier  # noqa: E402
from timing import per_call_us  # noqa: E402

N_BOATS = 3
R = 360
TARGET_CORE_US_PER_BOAT = 10.0
BUDGET_CORE_US_PER_FRAME = 10.0
TARGET_NODE_P99_MS = 2.0


def course_like_scans(rng: np.random.Generator, n_frames: int, n_boats: int):
    """Scans like the sim's: a target area seen over a few dozen rays (+inf elsewhere) and a
    boundary that every ray hits, 1 to 150 m away."""
    theta = 2 * np.pi * np.arange(R) / R
    target = np.full((n_frames, n_boats, R), np.inf)
    bearing = rng.uniform(0, 2 * np.pi, (n_frames, n_boats, 1))
    distance = rng.uniform(10.0, 180.0, (n_frames, n_boats, 1))
    half_width = np.arctan2(10.0, distance)
    off = np.angle(np.exp(1j * (theta - bearing)))
    hit = np.abs(off) <= half_width
    target[hit] = np.broadcast_to(distance, target.shape)[hit] / np.cos(off[hit])
    boundary = rng.uniform(1.0, 150.0, (n_frames, n_boats, 1)) * (1 + 0.5 * np.cos(theta + bearing)) + 1.0
    wind = rng.normal(0.0, 3.0, (n_frames, n_boats, 2))
    return target, boundary, wind


def best_and_median_us(fn, frames: int, repeats: int) -> tuple[float, float]:
    times = per_call_us(fn, frames, repeats)
    return min(times), statistics.median(times)


def fft_reference(nf: NearnessFourier):
    n = nf.config.harmonics_target
    weights = nf.weights[: 2 * n + 1]
    scale = -1.0 / nf.config.length_scale_m

    def state(target, boundary, wind):
        l = np.exp(np.stack([target, boundary], axis=1) * scale)  # exp(-inf) = 0
        spectrum = np.fft.rfft(l, axis=-1)[..., : n + 1]
        out = np.empty((target.shape[0], nf.state_size))
        blocks = out[:, :-2].reshape(-1, 2, 2 * n + 1)
        blocks[..., 0] = spectrum[..., 0].real / R
        blocks[..., 1::2] = spectrum[..., 1:].real * (2.0 / R)
        blocks[..., 2::2] = spectrum[..., 1:].imag * (-2.0 / R)
        blocks *= weights
        out[:, -2:] = wind * nf.config.weight_wind
        return out

    return state


def per_boat_loop_reference(nf: NearnessFourier):
    n = nf.config.harmonics_target
    theta = 2 * np.pi * np.arange(R) / R
    basis = np.empty((R, 2 * n + 1))
    basis[:, 0] = 1.0 / R
    for k in range(1, n + 1):
        basis[:, 2 * k - 1] = 2.0 / R * np.cos(k * theta)
        basis[:, 2 * k] = 2.0 / R * np.sin(k * theta)
    basis *= nf.weights[: 2 * n + 1]
    scale = -1.0 / nf.config.length_scale_m

    def state(target, boundary, wind):
        out = np.empty((target.shape[0], nf.state_size))
        for b in range(target.shape[0]):
            out[b, : 2 * n + 1] = np.exp(target[b] * scale) @ basis
            out[b, 2 * n + 1 : -2] = np.exp(boundary[b] * scale) @ basis
            out[b, -2:] = wind[b] * nf.config.weight_wind
        return out

    return state


def bench_core(frames: int, repeats: int) -> dict[str, float]:
    rng = np.random.default_rng(0)
    nf = NearnessFourier()
    pool = 8  # frames cycled through: small, as the sim's scans are hot in cache when perception reads them
    target, boundary, wind = course_like_scans(rng, pool, N_BOATS)
    target32, boundary32 = target.astype(np.float32), boundary.astype(np.float32)
    out = np.empty((N_BOATS, nf.state_size))
    out32 = np.empty((N_BOATS, nf.state_size), dtype=np.float32)
    fft_state, loop_state = fft_reference(nf), per_boat_loop_reference(nf)
    check_t, check_b, check_w = course_like_scans(rng, 256, N_BOATS)
    for k in range(256):  # the references agree with the core
        ours = nf.state(check_t[k], check_b[k], check_w[k])
        assert np.allclose(ours, fft_state(check_t[k], check_b[k], check_w[k]), rtol=0, atol=1e-14)
        assert np.allclose(ours, loop_state(check_t[k], check_b[k], check_w[k]), rtol=0, atol=1e-14)
    nf.state(target32[0], boundary32[0], wind[0], out=out32)
    nf.state(target32[0, 0], boundary32[0, 0], wind[0, 0], dtype=np.float32)
    cases = {
        "core, 3 boats batched, float64": lambda k: nf.state(target[k % pool], boundary[k % pool], wind[k % pool],
                                                             out=out),
        "core, 3 boats batched, float32 in/out": lambda k: nf.state(
            target32[k % pool], boundary32[k % pool], wind[k % pool], out=out32),
        "core, 1 boat (the node's call)": lambda k: nf.state(
            target32[k % pool, 0], boundary32[k % pool, 0], wind[k % pool, 0], dtype=np.float32),
        "np.fft.rfft, 3 boats vectorised": lambda k: fft_state(target[k % pool], boundary[k % pool], wind[k % pool]),
        "plain per-boat loop, 3 boats": lambda k: loop_state(target[k % pool], boundary[k % pool], wind[k % pool]),
    }
    results = {}
    print(f"core: {N_BOATS} boats x 2 signals x {R} rays, N = 17, 72 values; best / median of {repeats} "
          f"repeats of {frames} frames")
    for name, fn in cases.items():
        best, median = best_and_median_us(fn, frames, repeats)
        results[name] = best
        print(f"  {name:42s} {best:8.2f} us/frame (median {median:7.2f})")
    ours = results["core, 3 boats batched, float64"]
    print(f"  per boat, batched: {ours / N_BOATS:.2f} us; rfft / core = "
          f"{results['np.fft.rfft, 3 boats vectorised'] / ours:.2f}x; per-boat loop / core = "
          f"{results['plain per-boat loop, 3 boats'] / ours:.2f}x")
    return results


def percentile(sorted_values, q):
    return sorted_values[min(len(sorted_values) - 1, int(math.ceil(q / 100 * len(sorted_values))) - 1)]


def bench_node(frames: int, warmup: int, blocks_n: int) -> dict[str, float]:
    from geometry_msgs.msg import Vector3Stamped
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sail_common.clock import frame_stamp
    from sail_common.description import publish_world
    from sail_common.qos import stream_qos
    from sail_common.testing import spin_until
    from sail_perception.nodes.perception_node import PerceptionNode
    from sail_sim.core import WorldConfig, default_course, describe
    from sensor_msgs.msg import LaserScan, PointCloud2

    namespace = f"bench_perception_{os.getpid()}"  # topics of our own, whatever else runs on the domain
    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    qos = stream_qos("lockstep")
    node = PerceptionNode(
        context=context, namespace=namespace, parameter_overrides=[Parameter("mode", value="lockstep")]
    )
    driver = Node("bench_driver", context=context)
    world_publisher = publish_world(driver, describe(WorldConfig(), default_course(), (namespace,)))  # noqa: F841
    executor.add_node(node)
    executor.add_node(driver)
    pub_target = driver.create_publisher(LaserScan, f"/{namespace}/scan/target", qos)
    pub_boundary = driver.create_publisher(LaserScan, f"/{namespace}/scan/boundary", qos)
    pub_wind = driver.create_publisher(Vector3Stamped, f"/{namespace}/apparent_wind", qos)
    arrivals: list[float] = []
    driver.create_subscription(PointCloud2, f"/{namespace}/state",
                               lambda _msg: arrivals.append(time.perf_counter()), qos)
    spin_until(executor, lambda: node.pairing is not None and pub_target.get_subscription_count()
               and pub_boundary.get_subscription_count() and pub_wind.get_subscription_count()
               and node.publisher.get_subscription_count(), 30.0, "the node's world and discovery")

    rng = np.random.default_rng(1)
    pool = 64
    target, boundary, wind = course_like_scans(rng, pool, 1)

    def scan(ranges) -> LaserScan:
        msg = LaserScan()
        msg.angle_min, msg.angle_increment, msg.angle_max = 0.0, math.radians(1.0), math.radians(359.0)
        msg.ranges = array.array("f", ranges.astype(np.float32).tobytes())
        return msg

    scans_t = [scan(target[k, 0]) for k in range(pool)]
    scans_b = [scan(boundary[k, 0]) for k in range(pool)]
    winds = []
    for k in range(pool):
        w = Vector3Stamped()
        w.vector.x, w.vector.y = float(wind[k, 0, 0]), float(wind[k, 0, 1])
        winds.append(w)

    def run_block(first_frame: int, n: int) -> list[float]:
        latencies = []
        for frame in range(first_frame, first_frame + n):
            k = frame % pool
            stamp = frame_stamp(frame + 1, 40.0)
            scans_t[k].header.stamp = scans_b[k].header.stamp = winds[k].header.stamp = stamp
            pub_wind.publish(winds[k])
            pub_target.publish(scans_t[k])
            expected = len(arrivals) + 1
            start = time.perf_counter()
            pub_boundary.publish(scans_b[k])
            spin_until(executor, lambda n=expected: len(arrivals) >= n, 10.0, "the state")
            latencies.append((arrivals[-1] - start) * 1e3)
        return sorted(latencies)

    run_block(0, warmup)
    blocks = [run_block(warmup + i * frames, frames) for i in range(blocks_n)]
    frames_done = warmup + blocks_n * frames
    faults = node.faults.total

    # The node's own share: its callbacks called directly, validation, core and publish included.
    handler_us = []
    for frame in range(2000):
        k = frame % pool
        stamp = frame_stamp(frames_done + 10 + frame, 40.0)
        scans_t[k].header.stamp = scans_b[k].header.stamp = winds[k].header.stamp = stamp
        start = time.perf_counter()
        node.on_wind(winds[k])
        node.on_scan("target", scans_t[k])
        node.on_scan("boundary", scans_b[k])
        handler_us.append((time.perf_counter() - start) * 1e6)
    for n in (node, driver):
        executor.remove_node(n)
        n.destroy_node()
    executor.shutdown()
    rclpy.try_shutdown(context=context)

    handler_us.sort()
    summaries = [{"p50_ms": percentile(b, 50), "p90_ms": percentile(b, 90), "p99_ms": percentile(b, 99),
                  "max_ms": b[-1]} for b in blocks]
    print(f"node: last scan published -> state received, {blocks_n} runs of {frames} frames after {warmup} warm-up, "
          f"one process, one executor, lockstep QoS; {faults} input faults")
    for i, r in enumerate(summaries):
        print(f"  run {i + 1}: latency p50 {r['p50_ms']:.3f} ms, p90 {r['p90_ms']:.3f} ms, p99 {r['p99_ms']:.3f} ms, "
              f"max {r['max_ms']:.3f} ms")
    result = dict(min(summaries, key=lambda r: r["p99_ms"]))  # the least disturbed run, as for the core
    result["handler_p50_us"] = percentile(handler_us, 50)
    result["handler_p99_us"] = percentile(handler_us, 99)
    print(f"  least disturbed run: p50 {result['p50_ms']:.3f} ms, p99 {result['p99_ms']:.3f} ms")
    print(f"  the node's handlers called directly (3 callbacks + publish): p50 {result['handler_p50_us']:.1f} us, "
          f"p99 {result['handler_p99_us']:.1f} us")
    if faults:
        raise RuntimeError(f"the node dropped {faults} benchmark inputs: {node.faults.counts}")
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=10000, help="node latency frames (>= 10,000 for the issue)")
    parser.add_argument("--warmup", type=int, default=500)
    parser.add_argument("--latency-runs", type=int, default=3, help="runs of --frames frames; the best p99 counts")
    parser.add_argument("--core-frames", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)

    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores (a shared machine "
          "inflates the medians and the node's tail)")
    core = bench_core(args.core_frames, args.repeats)
    node = bench_node(args.frames, args.warmup, args.latency_runs)
    per_frame = core["core, 3 boats batched, float64"]
    checks = [
        (f"core <= {TARGET_CORE_US_PER_BOAT} us per boat batched", per_frame / N_BOATS <= TARGET_CORE_US_PER_BOAT),
        (f"node p99 <= {TARGET_NODE_P99_MS} ms", node["p99_ms"] <= TARGET_NODE_P99_MS),
    ]
    print(f"trainer budget ~{BUDGET_CORE_US_PER_FRAME} us per 3-boat frame: "
          f"{'met' if per_frame <= BUDGET_CORE_US_PER_FRAME else 'MISSED'} ({per_frame:.2f} us)")
    for what, ok in checks:
        print(f"target {what}: {'met' if ok else 'MISSED'}")
    return 0 if all(ok for _, ok in checks) else 1


if __name__ == "__main__":
    sys.exit(main())
