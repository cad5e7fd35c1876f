"""Benchmark of sail_sim.core: physics + both scans per frame, for 1, 3 and 36 boats.

Prints world-steps/s and boat-steps/s of ``World.step`` + ``World.observe`` (numba kernels)
beside a straightforward NumPy reference measured in the same run (per boat: the same
physics in NumPy scalars, then every ray against every edge by broadcasting), and the ratio.
Targets: >= 100k boat-steps/s per core for physics + scans; <= ~20 us per frame for 3 boats.

It also measures sim_node in lockstep in one process, answered by an echo peer that sends
cmd_vel as soon as each boat's odom arrives (the sim's share of the graph's >= 400 frames/s).

Run: ``NUMBA_CACHE_DIR=build/numba_cache .venv/bin/python bench/bench_sim.py [--seconds S] [--no-node]``
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(os.path.dirname(__file__), "..", "build", "numba_cache"))

import numpy as np  # noqa: E402
from sail_sim.core import World, WorldConfig, default_course  # noqa: E402
from sail_sim.core.reference import reference_scans  # noqa: E402

TARGET_BOAT_STEPS_PER_S = 100_000
TARGET_US_PER_FRAME_3_BOATS = 20.0


class NumpyReferenceWorld:
    """The same world, boat by boat in NumPy: physics as in the kernels, scans by rays x edges."""

    def __init__(self, config: WorldConfig, n_boats: int):
        self.cfg = config
        self.course = default_course()
        starts = self.course.starts[np.arange(n_boats) % len(self.course.starts)]
        self.pose = starts.copy()
        self.vel = np.zeros((n_boats, 2))
        self.target_index = np.zeros(n_boats, dtype=int)
        self.wind = config.true_wind_map()

    def step(self, cmd: np.ndarray) -> None:
        cfg = self.cfg
        dt = cfg.dt_s
        for b in range(len(self.pose)):
            rate = float(np.clip(cmd[b], -cfg.max_yaw_rate_radps, cfg.max_yaw_rate_radps))
            yaw = (self.pose[b, 2] + rate * dt + math.pi) % (2 * math.pi) - math.pi
            rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
            aw = rot.T @ self.wind - self.vel[b]
            w = float(np.linalg.norm(aw))
            force = cfg.sail_coeff_n_per_mps2 * w * np.array([w + aw[0], aw[1]])
            drag = np.array([cfg.surge_drag_coeff_n_per_mps2, cfg.sway_drag_coeff_n_per_mps2])
            k = dt / cfg.boat_mass_kg
            self.vel[b] = (self.vel[b] + k * force) / (1.0 + k * drag * np.abs(self.vel[b]))
            self.pose[b, :2] += dt * (rot @ self.vel[b])
            self.pose[b, 2] = yaw
        # (boundary crossing and referee omitted: the scans dominate the cost)

    def observe(self):
        inside = self.course.inside_target(self.target_index, self.pose[:, :2])
        return reference_scans(self.pose, self.course.boundary, list(self.course.targets), self.target_index, inside)


def rate_of(step_and_observe, seconds: float) -> float:
    """Frames per second of ``step_and_observe``, best of three runs of ~seconds/3."""
    best = 0.0
    for _ in range(3):
        n, t0 = 0, time.perf_counter()
        while True:
            for _ in range(50):
                step_and_observe()
            n += 50
            elapsed = time.perf_counter() - t0
            if elapsed > seconds / 3:
                break
        best = max(best, n / elapsed)
    return best


def node_lockstep_rate(seconds: float, boats=("teacher", "robot1", "robot2")) -> tuple[float, int]:
    """Frames/s of sim_node in lockstep, in-process with an echo peer; and its lockstep timeouts.

    The peer listens to every per-frame output of each boat (the sim's start gate waits for a listener of
    each) and answers each odom at once with a TwistStamped stamped with that odom's frame.
    """
    from sail_common.domain import claim_domain

    domain = claim_domain()  # a free domain of this process's own, on localhost; before the imports that read it
    from geometry_msgs.msg import TwistStamped, Vector3Stamped
    from nav_msgs.msg import Odometry
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sail_common.qos import COMMAND, stream_qos
    from sail_common.testing import spin_until
    from sail_sim.nodes.sim_node import SimNode
    from sensor_msgs.msg import LaserScan, PointCloud2

    context = Context()
    rclpy.init(context=context, domain_id=domain)
    executor = SingleThreadedExecutor(context=context)
    qos = stream_qos("lockstep")
    try:
        sim = SimNode(context=context, parameter_overrides=[Parameter("mode", value="lockstep"),
                                                             Parameter("boats", value=list(boats))])
        peer = Node("bench_echo", context=context)
        executor.add_node(sim)
        executor.add_node(peer)
        publishers = {b: peer.create_publisher(TwistStamped, f"{b}/cmd_vel", COMMAND) for b in boats}

        def answer(boat: str, odom: Odometry) -> None:
            msg = TwistStamped()
            msg.header.stamp = odom.header.stamp
            publishers[boat].publish(msg)

        for b in boats:
            peer.create_subscription(Odometry, f"{b}/odom", lambda m, b=b: answer(b, m), qos)
            for kind, leaf in ((Vector3Stamped, "apparent_wind"), (LaserScan, "scan/target"),
                               (LaserScan, "scan/boundary"), (PointCloud2, "reward")):
                peer.create_subscription(kind, f"{b}/{leaf}", lambda _m: None, qos)
        spin_until(executor, lambda: sim.frames_published >= 20, 30.0, "20 frames answered by the echo peer")
        first, t0 = sim.frames_published, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            executor.spin_once(timeout_sec=0.05)
        return (sim.frames_published - first) / (time.perf_counter() - t0), sim.lockstep_timeouts
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=1.5, help="measuring time per case and implementation")
    parser.add_argument("--no-node", action="store_true", help="skip the sim_node lockstep measurement")
    args = parser.parse_args()
    config = WorldConfig()
    print("sail_sim.core: World.step + World.observe (physics, referee, both 360-ray scans) per frame")
    print(f"{'boats':>5} {'impl':>9} {'world-steps/s':>14} {'boat-steps/s':>13} {'us/frame':>9} {'ratio':>7}")
    ok = True
    for n_boats in (1, 3, 36):
        world = World(config, boat_names=[f"boat{i}" for i in range(n_boats)])
        ref = NumpyReferenceWorld(config, n_boats)
        rng = np.random.default_rng(0)
        cmds = rng.uniform(-0.5, 0.5, (256, n_boats)) * config.max_yaw_rate_radps
        # Same frames, same answers: the kernel and the reference agree before they are timed.
        for k in range(20):
            world.step(cmds[k])
            ref.step(cmds[k])
        obs = world.observe()
        target_ref, boundary_ref = ref.observe()
        assert np.allclose(obs.pose, ref.pose, atol=1e-9), "reference physics diverged"
        assert np.allclose(obs.boundary_ranges, boundary_ref, rtol=1e-9), "reference boundary scan differs"
        assert np.array_equal(np.isinf(obs.target_ranges), np.isinf(target_ref)), "reference target scan differs"
        counter = [0]

        def fast(world=world, cmds=cmds, counter=counter):
            world.step(cmds[counter[0] & 255])
            world.observe()
            counter[0] += 1

        def slow(ref=ref, cmds=cmds, counter=counter):
            ref.step(cmds[counter[0] & 255])
            ref.observe()
            counter[0] += 1

        world.reset()
        fast_rate = rate_of(fast, args.seconds)
        slow_rate = rate_of(slow, args.seconds / 3)
        ratio = fast_rate / slow_rate
        print(f"{n_boats:>5} {'numba':>9} {fast_rate:>14,.0f} {fast_rate * n_boats:>13,.0f} {1e6 / fast_rate:>9.1f}"
              f" {ratio:>6.0f}x")
        print(f"{n_boats:>5} {'numpy ref':>9} {slow_rate:>14,.0f} {slow_rate * n_boats:>13,.0f}"
              f" {1e6 / slow_rate:>9.1f} {'1x':>7}")
        if n_boats == 3:
            ok &= 1e6 / fast_rate <= TARGET_US_PER_FRAME_3_BOATS * 1.5
        ok &= fast_rate * n_boats >= TARGET_BOAT_STEPS_PER_S or n_boats == 1
    if not args.no_node:
        fps, timeouts = node_lockstep_rate(max(2.0, 2 * args.seconds))
        print(f"sim_node lockstep, 3 boats, in-process echo peer: {fps:,.0f} frames/s ({timeouts} timeouts)")
    print(f"targets: >= {TARGET_BOAT_STEPS_PER_S:,} boat-steps/s (3 and 36 boats), "
          f"~{TARGET_US_PER_FRAME_3_BOATS:.0f} us/frame for 3 boats: {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
