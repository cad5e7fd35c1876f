"""perception_node through a real rclpy executor: hand-made scans and wind in, state out."""

from __future__ import annotations

import array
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
from sail_common.clock import stamp_ns
from sail_common.qos import LATCHED, stream_qos
from sail_common.testing import MessageCollector, spin_until, wait_for_count
from sail_perception.core import NearnessFourier
from sail_perception.nodes.perception_node import PerceptionNode
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float32MultiArray, String

NS = "robot1"
R = 360
RNG = np.random.default_rng(42)


def stamp(k: int) -> Time:
    return Time(sec=k // 40, nanosec=(k % 40) * 25_000_000)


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


def random_ranges(miss_fraction=0.5):
    r = RNG.uniform(0.5, 150.0, R)
    r[RNG.random(R) < miss_fraction] = np.inf
    return r


class Rig:
    """The node under test, a driver node publishing its inputs, and collectors of its outputs."""

    def __init__(self, context, executor, mode="lockstep", overrides=()):
        self.executor = executor
        self.node = PerceptionNode(
            context=context, namespace=NS,
            parameter_overrides=[Parameter("mode", value=mode), *overrides],
        )
        self.driver = Node("driver", context=context)
        executor.add_node(self.node)
        executor.add_node(self.driver)
        qos = stream_qos(mode)
        self.pubs = {
            "target": self.driver.create_publisher(LaserScan, f"/{NS}/scan/target", qos),
            "boundary": self.driver.create_publisher(LaserScan, f"/{NS}/scan/boundary", qos),
            "wind": self.driver.create_publisher(Vector3Stamped, f"/{NS}/apparent_wind", qos),
        }
        self.states = MessageCollector(self.driver, Float32MultiArray, f"/{NS}/state", qos)
        self.faults = MessageCollector(self.driver, String, f"/{NS}/sail_perception/input_faults", LATCHED)
        for pub in self.pubs.values():
            wait_for_count(executor, pub.get_subscription_count, 1, what=f"subscribers of {pub.topic_name}")
        wait_for_count(executor, lambda: self.node._publisher.get_subscription_count(), 1, what="state subscriber")

    def send(self, which: str, msg) -> None:
        self.pubs[which].publish(msg)

    def triple(self, k, target, boundary, wind_xy, order=("target", "boundary", "wind")) -> None:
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


def expected_state(target, boundary, wind_xy) -> np.ndarray:
    """What the wire must carry: the core on float32 ranges, rounded once to float32."""
    nf = NearnessFourier()
    return nf.state(
        np.asarray(target, np.float32), np.asarray(boundary, np.float32), np.array(wind_xy)
    ).astype(np.float32)


def test_a_triple_gives_one_labelled_state_equal_to_the_core(rig):
    target, boundary = random_ranges(), random_ranges(0.0)
    rig.triple(1, target, boundary, (2.5, -1.0), order=("wind", "boundary", "target"))
    (msg,) = rig.wait_states(1)
    dims = [(d.label, d.size, d.stride) for d in msg.layout.dim]
    assert dims == [("target_coefficients", 35, 35), ("boundary_coefficients", 35, 35), ("apparent_wind", 2, 2)]
    assert msg.layout.data_offset == 0
    data = np.array(msg.data, dtype=np.float32)
    assert data.shape == (72,)
    np.testing.assert_array_equal(data, expected_state(target, boundary, (2.5, -1.0)))
    # A second frame gives exactly one more state; the fault counts stay empty.
    rig.triple(2, random_ranges(), random_ranges(0.0), (0.0, 3.0))
    rig.wait_states(2)
    assert rig.node.states_published == 2 and len(rig.states.messages) == 2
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

    # The node lives on and answers the next valid triple.
    rig.triple(2, good_t, good_b, (1.0, 1.0))
    (msg,) = rig.wait_states(1)
    np.testing.assert_array_equal(np.array(msg.data, np.float32), expected_state(good_t, good_b, (1.0, 1.0)))
    # A message older than the last state, and a duplicate stamp, are dropped too.
    rig.send("target", scan(1, good_t))
    expect("scan/target:stale stamp")
    rig.send("boundary", scan(3, good_b))
    rig.send("boundary", scan(3, good_b))
    expect("scan/boundary:duplicate stamp")
    assert rig.node.states_published == 1


def test_mismatched_stamps_never_pair_and_stale_partials_are_discarded(rig):
    t, b = random_ranges(), random_ranges(0.0)
    # Three frames with one part missing each: no state may come of them.
    rig.send("target", scan(10, t))
    rig.send("boundary", scan(11, b))
    rig.send("wind", wind(12, 1.0, 0.0))
    rig.send("target", scan(12, t))
    spin_until(rig.executor, lambda: len(rig.node._pending) == 3, 10.0, "three pending stamps")
    assert rig.node.states_published == 0
    # Frame 13 completes: the three incomplete ones can never complete and are discarded.
    rig.triple(13, t, b, (0.5, 0.5))
    (msg,) = rig.wait_states(1)
    np.testing.assert_array_equal(np.array(msg.data, np.float32), expected_state(t, b, (0.5, 0.5)))
    rig.wait_faults({"pairing:incomplete triple": 3})
    assert rig.node._pending == {}


def test_pairing_buffer_is_bounded(ros_context, executor):
    rig = Rig(ros_context, executor, overrides=[Parameter("pairing_buffer", value=2)])
    t = random_ranges()
    for k in range(1, 6):
        rig.send("target", scan(k, t))
    rig.wait_faults({"pairing:incomplete triple": 3})
    assert sorted(rig.node._pending) == [4 * 25_000_000, 5 * 25_000_000]


def test_realtime_mode_uses_sensor_data_qos_and_still_answers(ros_context, executor):
    rig = Rig(ros_context, executor, mode="realtime")
    assert rig.node._publisher.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    assert {s.qos_profile.reliability for s in rig.node.subscriptions} == {ReliabilityPolicy.BEST_EFFORT}
    t, b = random_ranges(), random_ranges(0.0)
    for k in range(1, 21):  # best effort may lose a message: then the next frame must do
        rig.triple(k, t, b, (1.0, 2.0))
        deadline = time.monotonic() + 1.0
        while not rig.states.messages and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        if rig.states.messages:
            break
    assert rig.states.messages, "no state in realtime mode after 20 frames"
    np.testing.assert_array_equal(np.array(rig.states.messages[0].data, np.float32), expected_state(t, b, (1.0, 2.0)))


def test_lockstep_mode_is_reliable(rig):
    assert rig.node._publisher.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert {s.qos_profile.reliability for s in rig.node.subscriptions} == {ReliabilityPolicy.RELIABLE}


def test_parameters_have_descriptors_and_shape_the_state(ros_context, executor):
    overrides = [Parameter("harmonics_target", value=3), Parameter("harmonics_boundary", value=9),
                 Parameter("length_scale_m", value=60.0)]
    rig = Rig(ros_context, executor, overrides=overrides)
    d = rig.node.describe_parameter("length_scale_m")
    assert d.description and d.read_only and d.floating_point_range[0].from_value == pytest.approx(1e-3)
    assert rig.node.describe_parameter("harmonics_target").integer_range[0].to_value == 17999
    t, b = random_ranges(), random_ranges(0.0)
    rig.triple(1, t, b, (0.0, 1.0))
    (msg,) = rig.wait_states(1)
    assert [(d.label, d.size) for d in msg.layout.dim] == [
        ("target_coefficients", 7), ("boundary_coefficients", 19), ("apparent_wind", 2)]
    assert len(msg.data) == 28
    core = NearnessFourier(rig.node.params.config())
    assert core.config.length_scale_m == 60.0
    np.testing.assert_array_equal(
        np.array(msg.data, np.float32),
        core.state(np.float32(t), np.float32(b), np.array([0.0, 1.0]), dtype=np.float32),
    )


@pytest.mark.parametrize(
    "overrides",
    [
        [Parameter("length_scale_m", value=-1.0)],
        [Parameter("mode", value="fast")],
        [Parameter("n_rays", value=362)],
        [Parameter("n_rays", value=720)],  # angle_increment no longer covers the circle
        [Parameter("harmonics_target", value=180)],  # more than 360 rays resolve
    ],
)
def test_bad_parameters_are_refused_at_start_up(ros_context, overrides):
    with pytest.raises(InvalidParameterValueException):
        PerceptionNode(context=ros_context, namespace=NS, parameter_overrides=overrides)


def test_other_scanner_geometry_is_accepted_when_configured(ros_context, executor):
    overrides = [Parameter("n_rays", value=720), Parameter("angle_increment_rad", value=math.pi / 360),
                 Parameter("angle_min_rad", value=-math.pi)]
    rig = Rig(ros_context, executor, overrides=overrides)
    theta = -math.pi + np.arange(720) * math.pi / 360
    ranges = np.where(np.cos(theta) > 0, 30.0, np.inf)  # a target ahead
    msgs = [scan(1, ranges, -math.pi, math.pi / 360) for _ in range(2)]
    rig.send("target", msgs[0])
    rig.send("boundary", msgs[1])
    rig.send("wind", wind(1, 0.0, 0.0))
    (msg,) = rig.wait_states(1)
    data = np.array(msg.data)
    # a1 > 0 (ahead), b1 ~ 0 (symmetric about the bow) in the bow frame, whatever angle_min is
    assert data[1] > 0.1 and abs(data[2]) < 1e-6


def test_the_handlers_never_raise_on_arbitrary_messages(ros_context):
    """Hypothesis drives the node's callbacks directly: every message either pairs or is counted."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    node = PerceptionNode(context=ros_context, namespace=NS)
    any_float = st.floats(allow_nan=True, allow_infinity=True, width=32)
    scans = st.builds(
        lambda k, n, fill, angle_min, increment: scan(k, np.full(n, fill), angle_min, increment),
        st.integers(0, 50), st.sampled_from([0, 1, 359, 360, 361, 720]), any_float,
        st.sampled_from([0.0, -math.pi, 1e-3]), st.sampled_from([ONE_DEG, -ONE_DEG, 2 * ONE_DEG]),
    )
    winds = st.builds(wind, st.integers(0, 50), st.floats(), st.floats())

    @settings(max_examples=200, deadline=None)
    @given(st.lists(st.tuples(st.integers(0, 2), scans, winds), max_size=6))
    def feed(messages):
        for slot, scan_msg, wind_msg in messages:
            msg = wind_msg if slot == 2 else scan_msg
            before = (node.faults.total, node.states_published)
            if slot == 2:
                node.on_wind(msg)
            else:
                node.on_scan(slot, msg)
            if (node.faults.total, node.states_published) == before:  # neither dropped nor published: kept
                assert node._pending[stamp_ns(msg.header.stamp)][slot] is not None
            assert len(node._pending) <= node.params.pairing_buffer

    feed()
    node.destroy_node()
