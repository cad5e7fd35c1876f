"""Lines out of a byte stream (bounded, whatever comes) and the pace of a recorded log's replay, on a given clock."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest
from sail_boat.core.lines import LineSplitter, ReplayPacer


def test_lines_split_at_lf_across_chunks_with_the_cr_dropped():
    splitter = LineSplitter(20)
    assert splitter.feed(b"$A*00\r\n$B") == [b"$A*00"]
    assert splitter.feed(b"C*01") == []
    assert splitter.feed(b"\r\n\n$D\n") == [b"$BC*01", b"", b"$D"]


def test_a_line_too_long_is_dropped_whole_and_the_next_one_read():
    splitter = LineSplitter(8)
    assert splitter.feed(b"12345678\r\n123456789\n") == [b"12345678", None]
    assert splitter.feed(b"x" * 5) == []
    assert splitter.feed(b"x" * 5) == []  # too long already: dropped as it comes, not kept
    assert splitter.feed(b"x" * 1000 + b"\nok\n") == [None, b"ok"]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.binary(max_size=64), max_size=40))
def test_the_buffer_never_holds_more_than_a_line(chunks):
    splitter = LineSplitter(16)
    for chunk in chunks:
        for line in splitter.feed(chunk):
            assert line is None or len(line) <= 17
        assert len(splitter._buffer) <= 17


def test_paced_lines_fall_due_as_their_recorded_times_are_apart():
    pacer = ReplayPacer(paced=True)
    assert pacer.due(None, now_s=100.0) == 100.0  # untimed lines before the first time: at once
    assert pacer.due(43_200.0, now_s=100.5) == 100.0  # the first timed line starts the pace
    assert pacer.due(None, now_s=100.5) == 100.0  # an untimed line goes with the one before it
    assert pacer.due(43_200.2, now_s=101.0) == pytest.approx(100.2)
    assert pacer.due(43_201.2, now_s=101.0) == pytest.approx(101.2)


def test_the_pace_wraps_at_midnight_and_restarts_on_a_step_back_or_a_gap():
    pacer = ReplayPacer(paced=True, max_gap_s=10.0)
    assert pacer.due(86_399.0, 0.0) == 0.0
    assert pacer.due(0.5, 0.0) == 1.5  # 23:59:59 -> 00:00:00.5
    assert pacer.due(0.0, 0.0) == 1.5  # back in time: due at once, the pace restarts there
    assert pacer.due(1.0, 0.0) == 2.5
    assert pacer.due(3600.0, 0.0) == 2.5  # an hour's gap (another session): no hour's wait
    assert pacer.due(3601.0, 0.0) == 3.5


def test_unpaced_every_line_is_due_at_once():
    pacer = ReplayPacer(paced=False)
    assert pacer.due(43_200.0, 5.0) == -math.inf and pacer.due(50_000.0, 5.0) == -math.inf


@pytest.mark.parametrize("paced", [True, False])
def test_the_logs_clock_counts_from_its_first_timed_line_at_any_pace(paced):
    pacer = ReplayPacer(paced=paced, max_gap_s=10.0)
    times = []
    for time_of_day in (None, 43_200.0, None, 43_200.25, 43_230.0, 43_231.0, 43_100.0, None):
        pacer.due(time_of_day, now_s=7.0)
        times.append(pacer.clock.time_s)
    # untimed before the first time: 0; untimed after one: its time; a 30 s gap and a step back go on from the last
    assert times == [0.0, 0.0, 0.0, 0.25, 0.25, 1.25, 1.25, 1.25]


def test_a_faster_rate_divides_the_recorded_intervals():
    pacer = ReplayPacer(paced=True, rate=4.0)
    assert [pacer.due(t, now_s=50.0) for t in (43_200.0, 43_201.0, 43_203.0)] == [50.0, 50.25, 50.75]
    assert pacer.clock.time_s == 3.0  # the log's own time is unchanged
    with pytest.raises(ValueError, match="positive"):
        ReplayPacer(paced=True, rate=0.0)
