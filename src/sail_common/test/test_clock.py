from sail_common.clock import frame_of, frame_stamp, stamp_ns


def test_frame_stamps_are_exact():
    assert stamp_ns(frame_stamp(0, 40.0)) == 0
    assert stamp_ns(frame_stamp(1, 40.0)) == 25_000_000
    t = frame_stamp(3_000_001, 40.0)
    assert (t.sec, t.nanosec) == (75000, 25_000_000)


def test_frame_of_inverts_frame_stamp_to_the_nearest_frame():
    for rate in (40.0, 30.0, 7.0):
        assert [frame_of(stamp_ns(frame_stamp(k, rate)), rate) for k in (0, 1, 2, 3_000_001)] == [0, 1, 2, 3_000_001]
    assert (frame_of(12_499_999, 40.0), frame_of(12_500_001, 40.0)) == (0, 1)
