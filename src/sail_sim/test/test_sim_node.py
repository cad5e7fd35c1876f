"""sim_node through a real rclpy executor: topics, types, stamps, answers, both stepping modes, services, faults."""

import json
import math
from pathlib import Path
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sail_common.clock import frame_stamp, stamp_ns
from sail_common.qos import COMMAND, LATCHED, PACING_WINDOW_FRAMES, stream_qos
from sail_common.records import REWARD
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from sail_common.world import TOPIC as WORLD_TOPIC
from sail_common.world import WorldDescription
from sail_sim.core import WorldConfig, world_of
from sail_sim.nodes.sim_node import SPECS, SimNode, unready_boats
from sensor_msgs.msg import LaserScan, PointCloud2
from std_msgs.msg import Bool, String
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray
import yaml

CONFIG = Path(__file__).resolve().parents[1] / "config" / "sim.yaml"
RATE = 40.0


def test_shipped_yaml_holds_the_declared_defaults():
    shipped = yaml.safe_load(CONFIG.read_text())["sail_sim"]["ros__parameters"]
    assert shipped == {s.name: s.default for s in SPECS}
    defaults = WorldConfig()
    for name in ("frame_rate_hz", "true_wind_speed_mps", "true_wind_from_deg", "max_turn_deg_per_frame",
                 "contact_resets_to_start", "dead_zone_half_angle_deg", "stall_speed_mps", "wind_shift_std_deg",
                 "wind_gust_std_fraction", "reward_target", "reward_boundary", "reward_stall", "reward_step",
                 "n_rays", "seed"):
        assert shipped[name] == getattr(defaults, name), name


def reward(msg: PointCloud2) -> float:
    assert REWARD.fault(msg) is None
    return float(REWARD.values(msg)[0])


class Harness:
    """The sim node plus a peer node that commands the boats and records every output."""

    def __init__(self, ros_context, executor, boats=("a", "b"), mode="lockstep", cli_args=None, **params):
        overrides = [Parameter("boats", value=list(boats)), Parameter("mode", value=mode)]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        self.sim = SimNode(context=ros_context, parameter_overrides=overrides, cli_args=cli_args)
        self.peer = Node("peer", context=ros_context)
        self.executor = executor
        executor.add_node(self.sim)
        executor.add_node(self.peer)
        qos = stream_qos(mode)
        self.boats = boats
        self.got = {}
        for b in boats:
            for leaf, kind in (("odom", Odometry), ("apparent_wind", Vector3Stamped), ("scan/target", LaserScan),
                               ("scan/boundary", LaserScan), ("reward", PointCloud2), ("event", String)):
                self.got[f"{b}/{leaf}"] = MessageCollector(self.peer, kind, f"{b}/{leaf}", qos).messages
        self.got["clock"] = MessageCollector(self.peer, Clock, "/clock", qos).messages
        self.got["wind"] = MessageCollector(self.peer, Vector3Stamped, "wind", qos).messages
        for b in boats:
            for pub in self.sim.outputs.boats[boats.index(b)].per_frame:
                wait_for_count(executor, pub.get_subscription_count, 1)
        wait_for_count(executor, lambda: self.sim.count_subscribers("/clock"), 1)
        wait_for_count(executor, lambda: self.sim.count_subscribers("/wind"), 1)
        # Lockstep starts when every cmd_vel has a publisher: only now, with every output subscribed.
        twist = self.sim.params.twist_boats
        self.cmd = {b: self.peer.create_publisher(Twist if b in twist else TwistStamped, f"{b}/cmd_vel", COMMAND)
                    for b in boats}

    def frames(self, boat):
        return len(self.got[f"{boat}/odom"])

    def wait_frames(self, n, boat=None, timeout_s=10.0):
        boats = [boat] if boat else self.boats
        spin_until(self.executor, lambda: all(self.frames(b) >= n and len(self.got[f"{b}/reward"]) >= n
                                              and len(self.got[f"{b}/scan/target"]) >= n for b in boats)
                   and len(self.got["clock"]) >= n and len(self.got["wind"]) >= n,
                   timeout_s, f"{n} frames")

    def newest_stamp(self, boat):
        return self.got[f"{boat}/odom"][-1].header.stamp

    def send(self, boat, yaw_rate, stamp=None):
        """Boat's command; a TwistStamped answers ``stamp``, by default the newest frame the peer has seen."""
        if boat in self.sim.params.twist_boats:
            msg = Twist()
            msg.angular.z = float(yaw_rate)
        else:
            msg = TwistStamped()
            msg.header.stamp = self.newest_stamp(boat) if stamp is None else stamp
            msg.twist.angular.z = float(yaw_rate)
        self.cmd[boat].publish(msg)

    def call(self, kind, name, request, timeout_s=10.0):
        client = self.peer.create_client(kind, name)
        spin_until(self.executor, client.service_is_ready, timeout_s, f"service {name}")
        future = client.call_async(request)
        spin_until(self.executor, future.done, timeout_s, f"response of {name}")
        self.peer.destroy_client(client)
        return future.result()

    def diagnostics(self):
        """A collector of /diagnostics; ``values()`` reads the latest report as {key: int}."""
        reports = MessageCollector(self.peer, DiagnosticArray, "/diagnostics").messages

        def values():
            return {kv.key: int(kv.value) for kv in reports[-1].status[0].values} if reports else {}

        return reports, values


@pytest.fixture
def lockstep(ros_context, executor):
    return Harness(ros_context, executor, lockstep_timeout=30.0)


def test_lockstep_frame_zero_has_every_topic_type_frame_and_stamp(lockstep):
    h = lockstep
    h.wait_frames(1)
    stamp = frame_stamp(0, RATE)
    assert h.got["clock"][0].clock == stamp and h.got["wind"][0].header.stamp == stamp
    w = h.got["wind"][0].vector
    assert math.degrees(math.atan2(-w.y, -w.x)) == pytest.approx(22.5)
    for b in h.boats:
        odom = h.got[f"{b}/odom"][0]
        assert odom.header.stamp == stamp and odom.header.frame_id == "map"
        assert odom.child_frame_id == f"{b}/base_link"
        aw = h.got[f"{b}/apparent_wind"][0]
        assert aw.header.stamp == stamp and aw.header.frame_id == f"{b}/base_link"
        for leaf in ("scan/target", "scan/boundary"):
            scan = h.got[f"{b}/{leaf}"][0]
            assert scan.header.stamp == stamp and scan.header.frame_id == f"{b}/base_link"
            assert len(scan.ranges) == 360
            assert scan.angle_min == 0.0
            assert scan.angle_increment == pytest.approx(math.radians(1.0))
            assert scan.angle_max == pytest.approx(math.radians(359.0))
            assert scan.range_min == 0.0 and math.isfinite(scan.range_max)
        assert np.isfinite(h.got[f"{b}/scan/boundary"][0].ranges).all()
        assert np.isinf(h.got[f"{b}/scan/target"][0].ranges).any()  # the target does not fill every direction
        first_reward = h.got[f"{b}/reward"][0]
        assert reward(first_reward) == 0.0 and first_reward.header.stamp == stamp  # nothing sailed before frame 0
    # The ranges are the world's own, in float32.
    obs = h.sim.world.observe()
    received = np.array(h.got["a/scan/boundary"][0].ranges)
    np.testing.assert_array_equal(received, obs.boundary_ranges[0].astype(np.float32))


def test_lockstep_steps_once_per_complete_answer_set(lockstep):
    h = lockstep
    h.wait_frames(1)
    turn = math.radians(1.0) * RATE
    for k in range(1, 16):
        h.send("a", 10.0 + k)  # more than the maximum: clamped
        spin_until(h.executor, lambda k=k: h.sim.answers.commands[0] == 10.0 + k, 5.0, "a's answer")
        assert h.sim.frames_published == k  # still waiting on b
        h.send("b", -0.5 * turn)
        h.wait_frames(k + 1)
    assert h.sim.frames_published == 16 and h.sim.world.frame == 15
    for b in h.boats:
        for leaf in ("odom", "apparent_wind", "scan/target", "scan/boundary", "reward"):
            stamps = [stamp_ns(m.header.stamp) for m in h.got[f"{b}/{leaf}"]]
            assert stamps == [stamp_ns(frame_stamp(k, RATE)) for k in range(16)], (b, leaf)
        assert [reward(m) for m in h.got[f"{b}/reward"]] == [0.0] + [-1.0] * 15
    assert [stamp_ns(m.clock) for m in h.got["clock"]] == [stamp_ns(frame_stamp(k, RATE)) for k in range(16)]
    odom_a = h.got["a/odom"]
    assert all(m.twist.twist.angular.z == pytest.approx(turn) for m in odom_a[1:])
    yaw = [2 * math.atan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w) for m in odom_a]
    assert np.allclose(np.diff(np.unwrap(yaw)), math.radians(1.0), atol=1e-9)
    assert all(m.twist.twist.angular.z == pytest.approx(-0.5 * turn) for m in h.got["b/odom"][1:])


def test_lockstep_survives_a_boat_that_never_answers(ros_context, executor):
    # 0.5 s: a answers within it even when the machine stalls the process for a quarter second.
    h = Harness(ros_context, executor, lockstep_timeout=0.5, lockstep_start_timeout=0.5)
    h.wait_frames(1)
    for k in range(1, 4):
        h.send("a", 0.0)
        h.wait_frames(k + 1)
    assert h.sim.lockstep_timeouts >= 3
    assert h.sim.faults.counts.get("b/cmd_vel:no answer within lockstep_timeout", 0) >= 3
    assert "a/cmd_vel:no answer within lockstep_timeout" not in h.sim.faults.counts


def test_lockstep_waits_only_for_the_lockstep_boats(ros_context, executor):
    h = Harness(ros_context, executor, lockstep_boats=["a"], lockstep_timeout=30.0)
    h.wait_frames(1)
    for k in range(1, 6):
        h.send("a", 0.0)
        h.wait_frames(k + 1)
    assert h.sim.frames_published == 6 and h.sim.lockstep_timeouts == 0
    h.send("b", 10.0)  # b's answer to frame 5 applies from the next step, without being waited for
    spin_until(h.executor, lambda: h.sim.answers.commands[1] == 10.0, 5.0, "b's command")
    h.send("a", 0.0)
    h.wait_frames(7)
    assert h.got["b/odom"][-1].twist.twist.angular.z == pytest.approx(math.radians(1.0) * RATE)
    h.send("a", 0.0)
    h.wait_frames(8)
    assert h.sim.answers.counts["unanswered"].tolist() == [0, 6]  # frames 0-4 and 6 stepped before b answered


def test_lockstep_starts_without_a_controller_after_the_timeout(ros_context, executor):
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter("mode", value="lockstep"),
                                                             Parameter("lockstep_timeout", value=0.05),
                                                             Parameter("lockstep_start_timeout", value=0.05)])
    executor.add_node(sim)
    spin_until(executor, lambda: sim.frames_published >= 3, 10.0, "frames without any controller")
    assert sim.lockstep_timeouts >= 2


def test_nan_commands_are_dropped_counted_and_do_not_answer(ros_context, executor):
    h = Harness(ros_context, executor, boats=("a",), lockstep_timeout=30.0)
    faults = MessageCollector(h.peer, String, "/sail_sim/input_faults", LATCHED)
    h.wait_frames(1)
    turn = math.radians(1.0) * RATE
    h.send("a", 0.5 * turn)
    h.wait_frames(2)
    for bad in (math.nan, math.inf, -math.inf):
        h.send("a", bad)
    spin_until(h.executor, lambda: len(h.sim.faults.counts) == 1 and h.sim.faults.total == 3, 10.0, "3 drops")
    assert h.sim.frames_published == 2  # a malformed command is no answer: the frame still waits
    for k in range(3, 6):
        h.send("a", 0.5 * turn)
        h.wait_frames(k)
    assert h.sim.faults.counts == {"a/cmd_vel:non-finite angular.z": 3}
    spin_until(h.executor, lambda: faults.messages and json.loads(faults.messages[-1].data).get(
        "a/cmd_vel:non-finite angular.z") == 3, 5.0, "published fault counts")
    # The last valid command held through the malformed ones.
    assert [m.twist.twist.angular.z for m in h.got["a/odom"][1:]] == pytest.approx([0.5 * turn] * 4)


def test_anchor_and_reset_services(lockstep):
    h = lockstep
    h.wait_frames(1)
    start = h.got["a/odom"][0].pose.pose.position
    for k in range(1, 41):
        h.send("a", 0.0)
        h.send("b", 0.0)
        h.wait_frames(k + 1)
    result = h.call(SetBool, "a/set_anchored", SetBool.Request(data=True))
    assert result.success and "anchored" in result.message
    n = h.frames("a")
    for k in range(n, n + 10):
        h.send("a", 1.0)
        h.send("b", 0.0)
        h.wait_frames(k + 1)
    anchored = h.got["a/odom"][n:]
    assert len({(m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.orientation.z) for m in anchored}) == 1
    assert all(m.twist.twist.linear.x == 0.0 and m.twist.twist.angular.z == 0.0 for m in anchored)
    assert [reward(m) for m in h.got["a/reward"][n:]] == [0.0] * 10
    assert h.got["b/odom"][-1].pose.pose.position != h.got["b/odom"][-2].pose.pose.position
    assert h.got["a/odom"][-1].pose.pose.position != start
    result = h.call(Trigger, "/sail_sim/reset", Trigger.Request())
    assert result.success
    assert h.call(SetBool, "a/set_anchored", SetBool.Request(data=False)).success
    frames = h.frames("a")
    h.send("a", 0.0)
    h.send("b", 0.0)
    h.wait_frames(frames + 1)
    after = h.got["a/odom"][-1]
    assert stamp_ns(after.header.stamp) == stamp_ns(frame_stamp(frames, RATE))  # the clock went on
    assert math.hypot(after.pose.pose.position.x - start.x, after.pose.pose.position.y - start.y) < 0.1


def test_events_are_published_with_their_reward(lockstep):
    h = lockstep
    h.wait_frames(1)
    h.sim.world.place_boat("a", 59.5, 0.0, math.radians(-30.0), velocity_body_mps=(6.0, 0.0))
    k = 1
    while not h.got["a/event"] and k < 40:
        h.send("a", 0.0)
        h.send("b", 0.0)
        h.wait_frames(k + 1)
        k += 1
    assert [m.data for m in h.got["a/event"]] == ["target_reached:east"]
    assert reward(h.got["a/reward"][-1]) == 1000.0 and not h.got["b/event"]


def test_realtime_mode_publishes_frames_clock_and_latched_markers(ros_context, executor):
    h = Harness(ros_context, executor, mode="realtime")
    h.wait_frames(5)
    h.peer.create_subscription(Odometry, "a/odom", lambda m: h.send("a", 10.0, m.header.stamp), stream_qos("realtime"))
    spin_until(h.executor, lambda: any(m.twist.twist.angular.z > 0 for m in h.got["a/odom"]), 10.0, "a turning")
    for b in h.boats:
        stamps = [stamp_ns(m.header.stamp) for m in h.got[f"{b}/odom"]]
        assert all(s % stamp_ns(frame_stamp(1, RATE)) == 0 for s in stamps) and stamps == sorted(set(stamps))
    assert all(len(m.ranges) == 360 for m in h.got["b/scan/target"])
    late = MessageCollector(h.peer, MarkerArray, "course/markers", LATCHED)
    late.wait(h.executor, 1)
    namespaces = {m.ns for m in late.messages[0].markers}
    assert {"boundary", "targets", "wind", "boats", "dead_zone"} <= namespaces


def test_realtime_diagnostics_count_frames_a_boat_left_unanswered(ros_context, executor):
    """Frames stepped before a boat answered them are its missed deadlines, reported on /diagnostics."""
    h = Harness(ros_context, executor, mode="realtime")
    # b answers every frame it hears of (as the agent does); a never answers.
    h.peer.create_subscription(Odometry, "b/odom", lambda m: h.send("b", 0.0, m.header.stamp), stream_qos("realtime"))
    reports, values = h.diagnostics()
    spin_until(executor, lambda: values().get("frames", 0) >= 80, 10.0, "a report after 80 frames")
    status, counts = reports[-1].status[0], values()
    assert status.name == "sail_sim: realtime stepping" and status.level == DiagnosticStatus.WARN
    assert counts["unanswered_frames:a"] == counts["frames"]  # every frame stepped without a's answer
    # b misses a frame only when this process stalls (the sim then steps several frames at once).
    assert counts["unanswered_frames:b"] <= counts["frames"] // 4, counts
    assert counts["lockstep_timeouts"] == 0 and counts["unknown_answers:b"] == 0
    assert counts["late_answers:a"] == counts["duplicate_answers:b"] == 0
    # An answer of b's that comes after its frame was stepped (a stall) is late: one per such frame at most.
    assert counts["late_answers:b"] <= counts["unanswered_frames:b"], counts


@pytest.mark.parametrize("name, value, reason", [
    ("mode", "fast", "not among"),
    ("lockstep_timeout", 0.0, "out of range"),
    ("true_wind_speed_mps", 100.0, "out of range"),
    ("lockstep_boats", ["zed"], "not among boats"),
    ("boats", ["a", "a"], "unique"),
    ("course_file", "/nonexistent/course.yaml", "cannot read"),
    ("twist_boats", ["zed"], "not among boats"),
    ("lockstep_boats", ["a", "a"], "unique"),
    ("n_rays", 90, "multiple of 4"),
    ("reward_step", 1000.0, "below reward_target"),
])
def test_refused_parameters_name_the_reason(ros_context, name, value, reason):
    with pytest.raises(InvalidParameterValueException, match=reason):
        SimNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])


def test_parameters_are_read_only_after_start(ros_context, executor):
    node = SimNode(context=ros_context, parameter_overrides=[Parameter("mode", value="lockstep")])
    result = node.set_parameters([Parameter("true_wind_speed_mps", value=3.0)])[0]
    assert not result.successful and "read-only" in result.reason
    node.destroy_node()


def test_a_course_file_is_loaded(ros_context, tmp_path):
    from sail_sim.core import default_course

    data = default_course().to_dict()
    data["starts"] = [[-30.0, -20.0, 90.0]]
    path = tmp_path / "course.yaml"
    path.write_text(yaml.safe_dump(data))
    node = SimNode(context=ros_context, parameter_overrides=[Parameter("course_file", value=str(path)),
                                                              Parameter("mode", value="lockstep")])
    assert node.world.observe().pose[:, :2].tolist() == [[-30.0, -20.0]] * 3
    node.destroy_node()


def test_frame_0_waits_for_the_start_timeout_not_the_frame_timeout(ros_context, executor):
    """A slow-starting controller gets lockstep_start_timeout for frame 0, then the short timeout applies."""
    h = Harness(ros_context, executor, boats=("a",), lockstep_timeout=0.05, lockstep_start_timeout=30.0)
    h.wait_frames(1)
    stop = time.monotonic() + 0.5  # ten frame timeouts: frame 0 must still be waiting
    while time.monotonic() < stop:
        executor.spin_once(timeout_sec=0.05)
    assert h.sim.frames_published == 1 and h.sim.lockstep_timeouts == 0
    h.send("a", 0.0)
    h.wait_frames(2)
    spin_until(executor, lambda: h.sim.lockstep_timeouts >= 1, 10.0, "the frame timeout after frame 0")


def test_lockstep_frame_0_waits_until_each_start_signal_says_true(ros_context, executor):
    """lockstep_start_after: with every listener and controller there, frame 0 still waits for a true on each
    latched Bool topic named (a recorder's ~/ready); a false keeps it waiting."""
    h = Harness(ros_context, executor, boats=("a",), lockstep_start_after=["/rec/ready"])
    wait_for_count(executor, lambda: h.sim.count_publishers("/a/cmd_vel"), 1)
    ready = h.peer.create_publisher(Bool, "/rec/ready", LATCHED)
    ready.publish(Bool(data=False))
    wait_for_count(executor, ready.get_subscription_count, 1)
    stop = time.monotonic() + 0.5  # ten lockstep checks
    while time.monotonic() < stop:
        executor.spin_once(timeout_sec=0.05)
    assert unready_boats(h.sim) == [] and h.sim.frames_published == 0
    ready.publish(Bool(data=True))
    h.wait_frames(1)
    assert h.sim.frames_published == 1 and h.sim.lockstep_timeouts == 0


def spin_for(executor, seconds: float) -> None:
    stop = time.monotonic() + seconds
    while time.monotonic() < stop:
        executor.spin_once(timeout_sec=0.05)


def test_lockstep_keeps_within_the_window_of_each_pacer_and_steps_on_its_progress(ros_context, executor):
    """lockstep_paced_by: a frame every boat has answered is published only once the pacer (a recorder's
    ~/progress) has taken the frame PACING_WINDOW_FRAMES before it; its progress steps the frame held."""
    h = Harness(ros_context, executor, boats=("a",), lockstep_timeout=30.0, lockstep_paced_by=["/rec/progress"])
    progress = h.peer.create_publisher(Clock, "/rec/progress", stream_qos("lockstep"))
    wait_for_count(executor, progress.get_subscription_count, 1)
    window = PACING_WINDOW_FRAMES
    for k in range(window):  # frames 0 .. window - 1 need nothing taken
        h.wait_frames(k + 1)
        h.send("a", 0.0)
    spin_for(executor, 0.5)
    assert (h.sim.frames_published, h.sim.world.frame) == (window, window - 1)  # frame `window` waits for 0
    for taken, published in ((0, window + 1), (3, window + 4)):
        progress.publish(Clock(clock=frame_stamp(taken, RATE)))
        h.wait_frames(h.frames("a") + 1)
        while h.frames("a") < published:
            h.send("a", 0.0)
            h.wait_frames(h.frames("a") + 1)
        h.send("a", 0.0)  # answers the newest frame: the next one waits for the pacer
        spin_for(executor, 0.3)
        assert h.sim.frames_published == published
    assert h.sim.lockstep_timeouts == 0 and h.sim.pacers.timeouts == 0


def test_a_silent_pacer_holds_a_frame_for_the_lockstep_timeout_then_is_passed_over(ros_context, executor):
    h = Harness(ros_context, executor, boats=("a",), lockstep_timeout=0.3, lockstep_paced_by=["/rec/progress"])
    reports, values = h.diagnostics()
    for _ in range(PACING_WINDOW_FRAMES + 10):
        h.wait_frames(h.frames("a") + 1)
        h.send("a", 0.0)
    h.wait_frames(PACING_WINDOW_FRAMES + 10)
    assert h.sim.pacers.timeouts == 1 and h.sim.lockstep_timeouts == 0
    spin_until(executor, lambda: values().get("lockstep_pacing_timeouts") == 1, 5.0, "the count on /diagnostics")


def test_realtime_keeps_to_wall_time_after_a_stall(ros_context, executor):
    """A late tick steps every frame due by then: sim time does not fall behind wall time."""
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter("mode", value="realtime")])
    executor.add_node(sim)
    try:
        spin_until(executor, lambda: sim.world.frame >= 4, 10.0, "realtime frames")
        before = sim.world.frame
        time.sleep(0.15)  # the executor stalls: six frames fall due without a tick
        # The tick falls inside one spin_once; due is bracketed by the times around it, so a stall of
        # the machine (a process may be paused now and then) widens the bracket, not the error.
        deadline = time.monotonic() + 1.0
        while sim.world.frame == before:
            assert time.monotonic() < deadline, "no tick after the stall"
            earliest = time.monotonic()
            executor.spin_once(timeout_sec=0.05)
            latest = time.monotonic()
        start = sim.schedule.start_s  # moves on by any frames given up
        assert int((earliest - start) * RATE) <= sim.world.frame <= int((latest - start) * RATE) + 1, (
            sim.world.frame, (earliest - start) * RATE, (latest - start) * RATE)
        assert sim.schedule.late_frames >= 4
        assert sim.frames_published == sim.world.frame + 1  # every frame stepped was published
    finally:
        executor.remove_node(sim)
        sim.destroy_node()


def test_an_answer_with_the_wrong_stamp_does_not_advance_lockstep(ros_context, executor):
    h = Harness(ros_context, executor, lockstep_timeout=30.0)
    faults = MessageCollector(h.peer, String, "/sail_sim/input_faults", LATCHED)
    reports, values = h.diagnostics()
    h.wait_frames(1)
    for k in range(1, 3):
        h.send("a", 0.0)
        h.send("b", 0.0)
        h.wait_frames(k + 1)
    h.send("a", 1.0, frame_stamp(0, RATE))  # frame 0 was stepped: late
    h.send("a", 1.0, frame_stamp(3, RATE))  # frame 3 is not published: unknown
    h.send("a", 1.0, Time(sec=0, nanosec=stamp_ns(frame_stamp(2, RATE)) + 1))  # no frame's stamp: unknown
    spin_until(executor, lambda: h.sim.faults.total == 3, 10.0, "three dropped answers")
    assert h.sim.faults.counts == {"a/cmd_vel:late answer (its frame was stepped)": 1,
                                   "a/cmd_vel:answer to a frame never published": 2}
    h.send("a", 0.5)  # the answer to frame 2
    h.send("a", 0.25)  # and a second one, while frame 2 waits for b: it replaces the first
    spin_until(executor, lambda: h.sim.answers.counts["duplicate"][0] == 1, 10.0, "the duplicate")
    assert h.sim.frames_published == 3 and h.sim.answers.commands[0] == 0.25  # frame 2 still waits for b
    h.send("b", 0.0)
    h.wait_frames(4)
    assert h.got["a/odom"][-1].twist.twist.angular.z == 0.25 and h.sim.faults.total == 3
    spin_until(executor, lambda: values().get("duplicate_answers:a") == 1, 10.0, "the duplicate on /diagnostics")
    assert values()["late_answers:a"] == 1 and values()["unknown_answers:a"] == 2
    assert [values()[f"{kind}:b"] for kind in ("late_answers", "unknown_answers", "duplicate_answers")] == [0, 0, 0]
    assert values()["unanswered_frames:a"] == values()["lockstep_timeouts"] == 0
    assert reports[-1].status[0].level == DiagnosticStatus.WARN
    spin_until(executor, lambda: faults.messages and sum(json.loads(faults.messages[-1].data).values()) == 3,
               5.0, "published fault counts")
    assert "a/cmd_vel:second answer to a frame" not in json.loads(faults.messages[-1].data)
    assert h.sim.frames_published == 4


def test_a_plain_twist_boat_answers_the_newest_frame(ros_context, executor):
    h = Harness(ros_context, executor, twist_boats=["b"], lockstep_timeout=30.0)
    assert h.cmd["b"].msg_type is Twist and h.cmd["a"].msg_type is TwistStamped
    h.wait_frames(1)
    for k in range(1, 6):
        h.send("a", 0.0)
        h.send("b", -0.1 * k)
        h.wait_frames(k + 1)
    assert h.sim.lockstep_timeouts == 0 and h.sim.faults.total == 0
    assert [m.twist.twist.angular.z for m in h.got["b/odom"][1:]] == pytest.approx([-0.1, -0.2, -0.3, -0.4, -0.5])
    assert h.sim.answers.counts["unanswered"].tolist() == [0, 0]


def test_the_world_description_is_published_latched_and_names_the_world(ros_context, executor):
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="lockstep"), Parameter("boats", value=["x", "y"]),
        Parameter("reward_target", value=500.0), Parameter("reward_stall", value=-30.0),
        Parameter("n_rays", value=180), Parameter("contact_resets_to_start", value=True)])
    executor.add_node(sim)
    late = Node("late_listener", context=ros_context)
    executor.add_node(late)
    [msg] = MessageCollector(late, String, WORLD_TOPIC, LATCHED).wait(executor, 1)
    world = WorldDescription.from_json(msg.data)
    assert (world.reward_target, world.n_rays, world.contact_resets_to_start, world.boats) == (
        500.0, 180, True, ("x", "y"))
    assert world.frame_rate_hz == RATE and world.turn_rate_radps == pytest.approx(math.radians(1.0) * RATE)
    assert world.targets_per_round == 2
    config, course = world_of(world)
    assert config == sim.world.config and config.reward_stall == -30.0 and course == sim.world.course


def test_a_scan_has_the_worlds_ray_count(ros_context, executor):
    h = Harness(ros_context, executor, boats=("a",), n_rays=8, lockstep_timeout=30.0)
    h.wait_frames(1)
    scan = h.got["a/scan/boundary"][0]
    assert len(scan.ranges) == 8 and scan.angle_increment == pytest.approx(math.radians(45.0))
    assert scan.angle_max == pytest.approx(math.radians(315.0))
    np.testing.assert_array_equal(scan.ranges, h.sim.world.observe().boundary_ranges[0].astype(np.float32))


def test_the_lockstep_start_watches_remapped_topics(ros_context, executor):
    """Under a remap the start gate waits for the controller and listeners on the topics as remapped."""
    remaps = ["--ros-args", "-r", "a/cmd_vel:=/elsewhere/cmd_vel", "-r", "a/odom:=/elsewhere/odom"]
    sim = SimNode(context=ros_context, cli_args=remaps, parameter_overrides=[
        Parameter("mode", value="lockstep"), Parameter("boats", value=["a"]),
        Parameter("lockstep_timeout", value=30.0)])
    peer = Node("peer", context=ros_context)
    executor.add_node(sim)
    executor.add_node(peer)
    assert sim._cmd_subs[0].topic_name == "/elsewhere/cmd_vel"
    qos = stream_qos("lockstep")
    odom = MessageCollector(peer, Odometry, "/elsewhere/odom", qos).messages
    for leaf, kind in (("apparent_wind", Vector3Stamped), ("scan/target", LaserScan), ("scan/boundary", LaserScan),
                       ("reward", PointCloud2)):
        MessageCollector(peer, kind, f"/a/{leaf}", qos)
    for pub in sim.outputs.boats[0].per_frame:
        wait_for_count(executor, pub.get_subscription_count, 1)
    peer.create_publisher(TwistStamped, "/a/cmd_vel", COMMAND)  # the topic as named, not as remapped
    wait_for_count(executor, lambda: sim.count_publishers("/a/cmd_vel"), 1)
    assert unready_boats(sim) == ["a"] and sim.frames_published == 0
    cmd = peer.create_publisher(TwistStamped, "/elsewhere/cmd_vel", COMMAND)
    spin_until(executor, lambda: sim.frames_published == 1 and odom, 10.0, "frame 0 once the remapped controller is up")
    msg = TwistStamped()
    msg.header.stamp = odom[0].header.stamp
    cmd.publish(msg)
    spin_until(executor, lambda: len(odom) == 2, 10.0, "frame 1 on the remapped answer")
    assert sim.lockstep_timeouts == 0 and sim.faults.total == 0


def test_a_second_publisher_of_the_clock_is_an_error_and_lockstep_holds_until_it_is_gone(lockstep):
    h = lockstep
    reports, values = h.diagnostics()
    h.wait_frames(1)
    rival = h.peer.create_publisher(Clock, "/clock", 10)
    spin_until(h.executor, lambda: values().get("publishers:/clock") == 2, 10.0, "the rival on /diagnostics")
    assert reports[-1].status[0].level == DiagnosticStatus.ERROR
    published = h.sim.frames_published
    h.send("a", 0.0)
    h.send("b", 0.0)
    spin_until(h.executor, lambda: h.sim._held, 10.0, "the held frame")
    assert h.sim.frames_published == published
    h.peer.destroy_publisher(rival)
    h.wait_frames(published + 1)
    spin_until(h.executor, lambda: reports[-1].status[0].level == DiagnosticStatus.OK, 10.0, "the error cleared")
    assert "publishers:/clock" not in values()


def test_another_odom_publisher_is_an_error_but_lockstep_goes_on(lockstep):
    h = lockstep
    reports, values = h.diagnostics()
    h.wait_frames(1)
    rival = h.peer.create_publisher(Odometry, "a/odom", 10)
    spin_until(h.executor, lambda: values().get(f"publishers:{h.sim.outputs.boats[0].odom_pub.topic_name}") == 2,
               10.0, "the rival on /diagnostics")
    assert reports[-1].status[0].level == DiagnosticStatus.ERROR
    for k in range(1, 4):
        h.send("a", 0.0)
        h.send("b", 0.0)
        h.wait_frames(k + 1)
    assert not h.sim._held
    h.peer.destroy_publisher(rival)


def test_a_command_publisher_of_the_wrong_type_is_an_error_and_diagnostics_carry_sim_time(lockstep):
    h = lockstep
    reports, _ = h.diagnostics()
    h.wait_frames(1)
    other = rclpy.Context()  # a participant of its own: one participant cannot hold a topic with two types
    rclpy.init(context=other)
    tool = Node("plain_twist_tool", context=other)
    plain = tool.create_publisher(Twist, "a/cmd_vel", COMMAND)  # boat a takes TwistStamped

    def wrong_types():
        return {kv.key: kv.value for kv in reports[-1].status[0].values if kv.key.startswith("wrong_type:")} \
            if reports else {}

    topic = h.sim._cmd_subs[0].topic_name
    spin_until(h.executor, lambda: wrong_types() == {f"wrong_type:{topic}": "geometry_msgs/msg/Twist"}, 10.0,
               "the wrong type on /diagnostics")
    assert reports[-1].status[0].level == DiagnosticStatus.ERROR
    assert stamp_ns(reports[-1].header.stamp) == stamp_ns(frame_stamp(h.sim.world.frame, RATE))  # sim time
    tool.destroy_publisher(plain)
    tool.destroy_node()
    rclpy.shutdown(context=other)
    spin_until(h.executor, lambda: reports[-1].status[0].level == DiagnosticStatus.OK and not wrong_types(), 10.0,
               "the error cleared")
