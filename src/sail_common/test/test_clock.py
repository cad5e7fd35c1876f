from sail_common.clock import frame_stamp, stamp_ns


def test_frame_stamps_are_exact():
    assert stamp_ns(frame_stamp(0, 40.0)) == 0
    assert stamp_ns(frame_stamp(1, 40.0)) == 25_000_000
    t = frame_stamp(3_000_001, 40.0)
    assert (t.sec, t.nanosec) == (75000, 25_000_000)
