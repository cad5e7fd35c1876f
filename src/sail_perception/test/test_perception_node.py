"""perception_node through a real rclpy executor: a world description, scans and wind in, state records out."""

from __future__ import annotations

import array
import itertools
import json
import math
import time

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
import numpy as np
import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy
from sail_common.clock import frame_stamp, stamp_ns
from sail_common.description import publish_world
from sail_common.qos import LATCHED, stream_qos
from sail_common.records import RecordLayout
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from sail_common.world import WorldMismatch
from sail_perception.core import NearnessFourier, PerceptionConfig
from sail_perception.nodes.perception_node import PerceptionNode
from sail_sim.core import WorldConfig, default_course, describe
from sensor_msgs.msg import LaserScan, PointCloud2
from std_msgs.msg import String

NS = "robot1"
BOATS = ("teacher", "robot1", "robot2")
R = 360
RNG = np.random.default_rng(42)
LAYOUT = RecordLayout([("target_coefficients", 35), ("boundary_coefficients", 35), ("apparent_wind", 2)])


def stamp(k: int) -> Time:
    return frame_stamp(k, 40.0)


ONE_DEG = math.radians(1.0)


def scan(k: int, ranges, angle_min=0.0, angle_increment=ONE_DEG) -> LaserScan:
    msg = LaserScan()
    msg.header.stamp = stamp(k)
    msg.header.frame_id = f"{NS}/base_link"
    msg.angle_min = angle_min
    msg.angle_increment = angle_increment
    msg.angle_max = angle_min + angle_increment * (len(ranges) - 1)
    msg.range_max = 1000.0
    msg.ranges = array.array("f", np.asarray(ranges, dtype=np.float32).tobytes())
    return msg


def wind(k: int, x: float, y: float) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp = stamp(k)
    msg.vector.x, msg.vector.y = x, y
    return msg


def random_ranges(miss_fraction=0.5, n=R):
    r = RNG.uniform(0.5, 150.0, n)
    r[RNG.random(n) < miss_fraction] = np.inf
    return r


class Rig:
    """The node under test, a driver node publishing the world and the node's inputs, and collectors of its outputs."""

    def __init__(self, context, executor, mode="lockstep", overrides=(), world_config=None):
        self.executor = executor
        self.driver = Node("driver", context=context)
        self.world = describe(world_config or WorldConfig(), default_course(), BOATS)
        self.world_publisher = publish_world(self.driver, self.world)
        self.node = PerceptionNode(
            context=context, namespace=NS,
            parameter_overrides=[Parameter("mode", value=mode), *overrides],
        )
        executor.add_node(self.node)
        executor.add_node(self.driver)
        qos = stream_qos(mode)
        self.pubs = {
            "target": self.driver.create_publisher(LaserScan, f"/{NS}/scan/target", qos),
            "boundary": self.driver.create_publisher(LaserScan, f"/{NS}/scan/boundary", qos),
            "wind": self.driver.create_publisher(Vector3Stamped, f"/{NS}/apparent_wind", qos),
        }
        self.states = MessageCollector(self.driver, PointCloud2, f"/{NS}/state", qos)
        self.faults = MessageCollector(self.driver, String, f"/{NS}/sail_perception/input_faults", LATCHED)
        spin_until(executor, lambda: self.node.pairing is not None, 10.0, "the world description")
        for pub in self.pubs.values():
            wait_for_count(executor, pub.get_subscription_count, 1, what=f"subscribers of {pub.topic_name}")
        wait_for_count(executor, self.node.publisher.get_subscription_count, 1, what="state subscriber")

    def send(self, which: str, msg) -> None:
        self.pubs[which].publish(msg)

    def frame(self, k, target, boundary, wind_xy, order=("target", "boundary", "wind")) -> None:
        msgs = {"target": scan(k, target), "boundary": scan(k, boundary), "wind": wind(k, *wind_xy)}
        for which in order:
            self.send(which, msgs[which])

    def wait_states(self, n: int) -> list:
        return self.states.wait(self.executor, n)

    def wait_faults(self, expected: dict) -> None:
        def matches():
            return bool(self.faults.messages) and json.loads(self.faults.messages[-1].data) == expected

        spin_until(self.executor, matches, 10.0, f"fault counts {expected}")


@pytest.fixture
def rig(ros_context, executor):
    return Rig(ros_context, executor)


def expected_state(target, boundary, wind_xy, config=None) -> np.ndarray:
    """What the wire must carry: the core on float32 ranges, rounded once to float32."""
    nf = NearnessFourier(config)
    return nf.state(
        np.asarray(target, np.float32), np.asarray(boundary, np.float32), np.array(wind_xy)
    ).astype(np.float32)


def values(msg: PointCloud2, layout: RecordLayout = LAYOUT) -> np.ndarray:
    assert layout.fault(msg) is None
    return layout.values(msg)


def test_a_frame_gives_one_state_record_equal_to_the_core(rig):
    target, boundary = random_ranges(), random_ranges(0.0)
    rig.frame(1, target, boundary, (2.5, -1.0), order=("wind", "boundary", "target"))
    (msg,) = rig.wait_states(1)
    assert [(f.name, f.count) for f in msg.fields] == list(LAYOUT.blocks)
    np.testing.assert_array_equal(values(msg), expected_state(target, boundary, (2.5, -1.0)))
    assert msg.header.frame_id == f"{NS}/base_link"
    # A second frame gives exactly one more state; the fault counts stay empty.
    rig.frame(2, random_ranges(), random_ranges(0.0), (0.0, 3.0))
    rig.wait_states(2)
    assert rig.node.states_published == 2 and len(rig.states.messages) == 2
    rig.wait_faults({})


def test_a_state_carries_its_scans_stamp(rig):
    k = 12_345  # 308.625 s: seconds and nanoseconds both in use
    rig.frame(k, random_ranges(), random_ranges(0.0), (1.0, 0.0))
    (msg,) = rig.wait_states(1)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (308, 625_000_000)
    assert stamp_ns(msg.header.stamp) == stamp_ns(stamp(k))


def test_frames_pair_by_stamp_in_a_burst_of_two_frames(rig):
    """Two frames arriving interleaved: target5, target6, boundary5, wind5, boundary6, wind6."""
    ranges = {k: (random_ranges(), random_ranges(0.0), (float(k), -1.0)) for k in (5, 6)}
    burst = [("target", 5), ("target", 6), ("boundary", 5), ("wind", 5), ("boundary", 6), ("wind", 6)]
    for which, k in burst:
        t, b, w = ranges[k]
        rig.send(which, {"target": scan(k, t), "boundary": scan(k, b), "wind": wind(k, *w)}[which])
    first, second = rig.wait_states(2)
    for msg, k in ((first, 5), (second, 6)):
        assert stamp_ns(msg.header.stamp) == stamp_ns(stamp(k))
        np.testing.assert_array_equal(values(msg), expected_state(*ranges[k]))
    rig.wait_faults({})


def interleavings(frames=(1, 2)):
    """Every arrival order of two frames' parts in which each topic delivers its own messages in order."""
    slots = [part for part in ("target", "boundary", "wind") for _ in frames]
    for order in sorted(set(itertools.permutations(slots))):
        seen = dict.fromkeys(("target", "boundary", "wind"), 0)
        sequence = []
        for part in order:
            sequence.append((part, seen[part]))
            seen[part] += 1
        yield sequence


def test_frames_pair_by_stamp_in_every_arrival_order(rig):
    """All 90 interleavings of two frames, each topic in order: two states, each of its own frame's parts."""
    orders = list(interleavings())
    assert len(orders) == 90
    t, b = random_ranges(), random_ranges(0.0)
    for n, order in enumerate(orders):
        frames = (2 * n + 1, 2 * n + 2)
        for part, index in order:
            k = frames[index]
            if part == "wind":
                rig.node.on_wind(wind(k, float(k), 0.0))
            else:
                rig.node.on_scan(part, scan(k, t if part == "target" else b))
        rig.wait_states(2 * n + 2)
    assert [stamp_ns(m.header.stamp) for m in rig.states.messages] == [stamp_ns(stamp(k)) for k in range(1, 181)]
    for k in (1, 2, 179, 180):
        np.testing.assert_array_equal(values(rig.states.messages[k - 1]), expected_state(t, b, (float(k), 0.0)))
    rig.wait_faults({})


def test_each_malformed_input_is_dropped_counted_and_survived(rig):
    good_t, good_b = random_ranges(), random_ranges(0.0)
    nan = good_t.copy()
    nan[7] = np.nan
    negative = good_b.copy()
    negative[100] = -1.0
    expected = {}

    def expect(key):
        expected[key] = expected.get(key, 0) + 1
        rig.wait_faults(expected)

    rig.send("target", scan(1, good_t[:-1]))
    expect("scan/target:wrong ray count")
    rig.send("boundary", scan(1, good_b, angle_min=-math.pi))
    expect("scan/boundary:wrong angle_min")
    rig.send("target", scan(1, good_t, angle_increment=-ONE_DEG))
    expect("scan/target:wrong angle_increment")
    rig.send("target", scan(1, nan))
    expect("scan/target:NaN range")
    rig.send("boundary", scan(1, negative))
    expect("scan/boundary:negative range")
    rig.send("wind", wind(1, math.nan, 0.0))
    expect("apparent_wind:non-finite apparent wind")
    rig.send("wind", wind(1, 1.0, math.inf))
    expect("apparent_wind:non-finite apparent wind")
    assert rig.node.states_published == 0

    # The node lives on and answers the next valid frame.
    rig.frame(2, good_t, good_b, (1.0, 1.0))
    (msg,) = rig.wait_states(1)
    np.testing.assert_array_equal(values(msg), expected_state(good_t, good_b, (1.0, 1.0)))
    # A message of a frame already released, and a second one of the same part, are dropped too.
    rig.send("target", scan(1, good_t))
    expect("scan/target:late stamp")
    rig.send("boundary", scan(3, good_b))
    rig.send("boundary", scan(3, good_b))
    expect("scan/boundary:duplicate stamp")
    assert rig.node.states_published == 1


def test_nan_angles_and_bad_range_limits_are_dropped(rig):
    t = random_ranges()
    expected = {}
    cases = [
        ("target", scan(1, t, angle_min=math.nan), "wrong angle_min"),
        ("boundary", scan(1, t, angle_increment=math.nan), "wrong angle_increment"),
    ]
    for which, msg, fault in cases:
        rig.send(which, msg)
        expected[f"scan/{which}:{fault}"] = 1
        rig.wait_faults(expected)
    swapped = scan(1, t)
    swapped.range_min, swapped.range_max = 10.0, 5.0
    rig.send("target", swapped)
    expected["scan/target:range_min and range_max not 0 <= range_min <= range_max"] = 1
    rig.wait_faults(expected)
    short = scan(1, np.full(R, 0.2))
    short.range_min = 0.5
    rig.send("boundary", short)
    expected["scan/boundary:range below range_min"] = 1
    rig.wait_faults(expected)
    assert rig.node.states_published == 0


def test_a_frame_stamped_far_in_the_future_is_dropped_and_states_go_on(rig):
    t, b = random_ranges(), random_ranges(0.0)
    rig.frame(1, t, b, (1.0, 0.0))
    rig.wait_states(1)
    rig.frame(40 * 2**30, t, b, (1.0, 0.0))  # about 2^30 s ahead
    rig.wait_faults({f"scan/{w}:stamp far ahead of the current frame": 1 for w in ("target", "boundary")}
                    | {"apparent_wind:stamp far ahead of the current frame": 1})
    for k in range(2, 6):
        rig.frame(k, t, b, (1.0, 0.0))
    states = rig.wait_states(5)
    assert [stamp_ns(m.header.stamp) for m in states] == [stamp_ns(stamp(k)) for k in range(1, 6)]
    assert rig.node.pairing.open_stamps == []


def test_a_restarted_sim_is_followed_after_three_frames(rig):
    t, b = random_ranges(), random_ranges(0.0)
    for k in range(1000, 1005):
        rig.frame(k, t, b, (1.0, 0.0))
    rig.wait_states(5)
    for k in range(0, 6):  # the sim starts again at frame 0
        rig.frame(k, t, b, (1.0, 0.0))
    states = rig.wait_states(5 + 4)
    assert [stamp_ns(m.header.stamp) for m in states[5:]] == [stamp_ns(stamp(k)) for k in range(2, 6)]
    assert rig.node.pairing.jumps == [(stamp_ns(stamp(1004)), stamp_ns(stamp(2)))]


def test_a_restarted_sims_world_description_lets_its_first_frame_through_at_once(rig):
    t, b = random_ranges(), random_ranges(0.0)
    for k in range(1000, 1003):
        rig.frame(k, t, b, (1.0, 0.0))
    rig.wait_states(3)
    restarted = publish_world(rig.driver, rig.world)  # a new sim publishes the same world
    spin_until(rig.executor, lambda: rig.node.world.restarts == 1, 10.0, "the restart")
    rig.frame(0, t, b, (1.0, 0.0))
    states = rig.wait_states(4)
    assert stamp_ns(states[-1].header.stamp) == 0 and rig.node.pairing.jumps == []
    rig.driver.destroy_publisher(restarted)


def test_mismatched_stamps_never_pair_and_older_incomplete_frames_are_dropped(rig):
    t, b = random_ranges(), random_ranges(0.0)
    # Three frames with parts missing: no state may come of them.
    rig.send("target", scan(10, t))
    rig.send("boundary", scan(11, b))
    rig.send("wind", wind(12, 1.0, 0.0))
    rig.send("target", scan(12, t))
    spin_until(rig.executor, lambda: len(rig.node.pairing.open_stamps) == 3, 10.0, "three open frames")
    assert rig.node.states_published == 0
    # Frame 13 completes: the three older ones can never complete and are dropped.
    rig.frame(13, t, b, (0.5, 0.5))
    (msg,) = rig.wait_states(1)
    assert stamp_ns(msg.header.stamp) == stamp_ns(stamp(13))
    np.testing.assert_array_equal(values(msg), expected_state(t, b, (0.5, 0.5)))
    rig.wait_faults({"pairing:incomplete frame, superseded": 3})
    assert rig.node.pairing.open_stamps == []


def test_pairing_buffer_is_bounded(ros_context, executor):
    rig = Rig(ros_context, executor, overrides=[Parameter("pairing_buffer", value=2)])
    t = random_ranges()
    for k in range(1, 6):
        rig.send("target", scan(k, t))
    rig.wait_faults({"pairing:incomplete frame, evicted": 3})
    assert rig.node.pairing.open_stamps == [stamp_ns(stamp(4)), stamp_ns(stamp(5))]


def test_nothing_per_frame_exists_before_the_world_description(ros_context, executor):
    node = PerceptionNode(context=ros_context, namespace=NS)
    executor.add_node(node)
    executor.spin_once(timeout_sec=0.1)
    assert node.pairing is None and not hasattr(node, "publisher")
    assert [s.topic_name for s in node.subscriptions] == ["/world_description"]
    for name in ("n_rays", "angle_min_rad", "angle_increment_rad"):  # the world's, not a parameter
        assert not node.has_parameter(name)


def test_the_ray_count_comes_from_the_world(ros_context, executor):
    try:
        world_config = WorldConfig(n_rays=720)
    except ValueError:
        pytest.skip("sail_sim's WorldConfig allows only 360 rays")
    rig = Rig(ros_context, executor, world_config=world_config)
    assert rig.node.n_rays == 720
    theta = np.arange(720) * math.pi / 360
    ahead = np.where(np.cos(theta) > 1e-9, 30.0, np.inf)  # a target ahead, symmetric about the bow
    rig.send("target", scan(1, random_ranges()))  # 360 rays: not this world's scans
    rig.wait_faults({"scan/target:wrong ray count": 1})
    rig.send("target", scan(2, ahead, angle_increment=math.pi / 360))
    rig.send("boundary", scan(2, ahead, angle_increment=math.pi / 360))
    rig.send("wind", wind(2, 0.0, 0.0))
    (msg,) = rig.wait_states(1)
    data = values(msg)
    np.testing.assert_array_equal(data, expected_state(ahead, ahead, (0.0, 0.0), PerceptionConfig(n_rays=720)))
    assert data[1] > 0.1 and abs(data[2]) < 1e-6  # a1 > 0 (ahead), b1 ~ 0 (symmetric about the bow)


def test_a_world_whose_scans_cannot_carry_the_harmonics_is_refused(ros_context, executor):
    driver = Node("driver", context=ros_context)
    publisher = publish_world(driver, describe(WorldConfig(), default_course(), BOATS))  # noqa: F841 - kept alive
    node = PerceptionNode(context=ros_context, namespace=NS, parameter_overrides=[
        Parameter("harmonics_target", value=180)])  # 360 rays resolve 179 at most
    executor.add_node(node)
    executor.add_node(driver)
    with pytest.raises(WorldMismatch, match="harmonics_target = 180"):
        spin_until(executor, lambda: False, 10.0, "the world description")


def test_realtime_mode_uses_sensor_data_qos_and_still_answers(ros_context, executor):
    rig = Rig(ros_context, executor, mode="realtime")
    assert rig.node.publisher.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    streams = [s for s in rig.node.subscriptions if s.topic_name != "/world_description"]
    assert {s.qos_profile.reliability for s in streams} == {ReliabilityPolicy.BEST_EFFORT}
    t, b = random_ranges(), random_ranges(0.0)
    for k in range(1, 21):  # best effort may lose a message: then the next frame must do
        rig.frame(k, t, b, (1.0, 2.0))
        deadline = time.monotonic() + 1.0
        while not rig.states.messages and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        if rig.states.messages:
            break
    assert rig.states.messages, "no state in realtime mode after 20 frames"
    np.testing.assert_array_equal(values(rig.states.messages[0]), expected_state(t, b, (1.0, 2.0)))


def test_lockstep_mode_is_reliable(rig):
    assert rig.node.publisher.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert {s.qos_profile.reliability for s in rig.node.subscriptions} == {ReliabilityPolicy.RELIABLE}


def test_parameters_have_descriptors_and_shape_the_state(ros_context, executor):
    overrides = [Parameter("harmonics_target", value=3), Parameter("harmonics_boundary", value=9),
                 Parameter("length_scale_m", value=60.0)]
    rig = Rig(ros_context, executor, overrides=overrides)
    d = rig.node.describe_parameter("length_scale_m")
    assert d.description and d.read_only and d.floating_point_range[0].from_value == pytest.approx(1e-3)
    assert rig.node.describe_parameter("harmonics_target").integer_range[0].to_value == 17999
    t, b = random_ranges(), random_ranges(0.0)
    rig.frame(1, t, b, (0.0, 1.0))
    (msg,) = rig.wait_states(1)
    layout = RecordLayout([("target_coefficients", 7), ("boundary_coefficients", 19), ("apparent_wind", 2)])
    config = rig.node.settings.config(R)
    assert config.length_scale_m == 60.0
    np.testing.assert_array_equal(values(msg, layout), expected_state(t, b, (0.0, 1.0), config))


@pytest.mark.parametrize("overrides", [[Parameter("length_scale_m", value=-1.0)], [Parameter("mode", value="fast")],
                                       [Parameter("harmonics_boundary", value=-1)]])
def test_bad_parameters_are_refused_at_start_up(ros_context, overrides):
    with pytest.raises(InvalidParameterValueException):
        PerceptionNode(context=ros_context, namespace=NS, parameter_overrides=overrides)


def test_the_handlers_never_raise_on_arbitrary_messages(rig):
    """Hypothesis drives the node's callbacks directly: every message is kept, released in a state, or counted."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    node = rig.node
    any_float = st.floats(allow_nan=True, allow_infinity=True, width=32)
    scans = st.builds(
        lambda k, n, fill, angle_min, increment: scan(k, np.full(n, fill), angle_min, increment),
        st.integers(0, 50), st.sampled_from([0, 1, 359, 360, 361, 720]), any_float,
        st.sampled_from([0.0, -math.pi, 1e-3]), st.sampled_from([ONE_DEG, -ONE_DEG, 2 * ONE_DEG]),
    )
    winds = st.builds(wind, st.integers(0, 50), st.floats(), st.floats())

    @settings(max_examples=200, deadline=None)
    @given(st.lists(st.tuples(st.sampled_from(["target", "boundary", "wind"]), scans, winds), max_size=6))
    def feed(messages):
        node.pairing.reset()
        for part, scan_msg, wind_msg in messages:
            msg = wind_msg if part == "wind" else scan_msg
            before = (node.faults.total, node.states_published)
            if part == "wind":
                node.on_wind(msg)
            else:
                node.on_scan(part, msg)
            if (node.faults.total, node.states_published) == before:  # neither dropped nor published: kept
                assert stamp_ns(msg.header.stamp) in node.pairing.open_stamps
            assert len(node.pairing.open_stamps) <= node.settings.pairing_buffer

    feed()


def test_one_node_serves_several_boats_each_on_its_own_topics_and_pairing(ros_context, executor):
    driver = Node("driver", context=ros_context)
    publisher = publish_world(driver, describe(WorldConfig(), default_course(), BOATS))  # noqa: F841 - kept alive
    served = ["teacher", "robot2"]
    node = PerceptionNode(context=ros_context, parameter_overrides=[Parameter("mode", value="lockstep"),
                                                                     Parameter("boats", value=served)])
    executor.add_node(node)
    executor.add_node(driver)
    qos = stream_qos("lockstep")
    spin_until(executor, lambda: node.pairing is not None, 10.0, "the world description")
    pubs = {(b, part): driver.create_publisher(kind, f"/{b}/{topic}", qos) for b in served
            for part, kind, topic in (("target", LaserScan, "scan/target"), ("boundary", LaserScan, "scan/boundary"),
                                      ("wind", Vector3Stamped, "apparent_wind"))}
    states = {b: MessageCollector(driver, PointCloud2, f"/{b}/state", qos) for b in served}
    faults = MessageCollector(driver, String, "/sail_perception/input_faults", LATCHED)
    for pub in pubs.values():
        wait_for_count(executor, pub.get_subscription_count, 1, what=f"subscribers of {pub.topic_name}")
    inputs = {b: (random_ranges(), random_ranges(0.0), (float(i), -1.0)) for i, b in enumerate(served)}
    pubs["robot2", "wind"].publish(wind(1, math.nan, 0.0))  # dropped and counted under robot2's topic
    for k in (1, 2):
        for b in reversed(served):  # the boats' parts interleaved: each boat pairs its own
            target, boundary, (x, y) = inputs[b]
            pubs[b, "target"].publish(scan(k, target))
            pubs[b, "wind"].publish(wind(k, x, y))
        for b in served:
            pubs[b, "boundary"].publish(scan(k, inputs[b][1]))
    for b in served:
        msgs = states[b].wait(executor, 2)
        assert [stamp_ns(m.header.stamp) for m in msgs] == [stamp_ns(stamp(k)) for k in (1, 2)]
        for msg in msgs:
            np.testing.assert_array_equal(values(msg), expected_state(*inputs[b]))
    spin_until(executor, lambda: bool(faults.messages) and json.loads(faults.messages[-1].data) == {
        "robot2/apparent_wind:non-finite apparent wind": 1}, 10.0, "robot2's counted fault")
