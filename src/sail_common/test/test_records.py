"""RecordLayout: round trip, float32 rounding, and every malformed layout named."""

import math

from builtin_interfaces.msg import Time
import numpy as np
import pytest
from sail_common.records import REWARD, RecordLayout

LAYOUT = RecordLayout([("a", 3), ("b", 2)])


def test_round_trip_is_float32_exact():
    values = np.array([0.1, -2.0, math.pi, 1e-8, 7.0])
    msg = LAYOUT.message(values, Time(sec=3, nanosec=25_000_000), "robot1/base_link")
    assert LAYOUT.fault(msg) is None
    assert msg.header.stamp.sec == 3 and msg.header.stamp.nanosec == 25_000_000
    np.testing.assert_array_equal(LAYOUT.values(msg), values.astype(np.float32))
    assert [(f.name, f.offset, f.count) for f in msg.fields] == [("a", 0, 3), ("b", 12, 2)]


def test_reward_record():
    msg = REWARD.message(np.array([-10000.0]), Time())
    assert REWARD.fault(msg) is None
    assert REWARD.values(msg)[0] == -10000.0


def test_wrong_size_refused_when_building():
    with pytest.raises(ValueError, match="5 values"):
        LAYOUT.message(np.zeros(4), Time())


@pytest.mark.parametrize("change, words", [
    (lambda m: setattr(m, "width", 2), "2 points"),
    (lambda m: setattr(m, "height", 0), "0 x 1 points"),
    (lambda m: setattr(m, "is_bigendian", True), "big-endian"),
    (lambda m: setattr(m, "point_step", 0), "point_step 0"),
    (lambda m: setattr(m, "data", bytes(16)), "16 bytes"),
    (lambda m: setattr(m, "fields", m.fields[:1]), "fields [('a', 3)]"),
    (lambda m: setattr(m.fields[1], "count", 4000000000), "fields"),
    (lambda m: setattr(m.fields[0], "datatype", 8), "float32"),
    (lambda m: setattr(m.fields[1], "offset", 99999), "fields"),
    (lambda m: setattr(m, "row_step", 0), "point_step"),
])
def test_malformed_layouts_are_named(change, words):
    msg = LAYOUT.message(np.zeros(5), Time())
    change(msg)
    fault = LAYOUT.fault(msg)
    assert fault is not None and words.replace("0 x 1 points", "0 x 1") in fault


def test_fill_reuses_a_message():
    msg = LAYOUT.message(np.zeros(5), Time(sec=1))
    same = LAYOUT.fill(msg, np.arange(5.0), Time(sec=2))
    assert same is msg and msg.header.stamp.sec == 2
    np.testing.assert_array_equal(LAYOUT.values(msg), np.arange(5.0, dtype=np.float32))
    with pytest.raises(ValueError, match="5 values"):
        LAYOUT.fill(msg, np.zeros(6), Time())
