"""FrameAssembler: every order of arrival, duplicates, losses, bursts and stamp jumps, without DDS or wall time."""

from itertools import permutations

import pytest
from sail_common.frames import FrameAssembler


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


PARTS = ("target", "boundary", "wind")


def assembler(**kwargs):
    clock = FakeClock()
    return FrameAssembler(PARTS, clock, **kwargs), clock


def stamps(frames):
    return [(f.stamp, f.complete) for f in frames]


@pytest.mark.parametrize("order", list(permutations(PARTS)))
def test_every_order_of_one_frame_completes_once(order):
    a, _ = assembler()
    released = []
    for part in order:
        released += a.offer(5, part, part.upper())
    assert stamps(released) == [(5, True)]
    assert released[0].parts == {p: p.upper() for p in PARTS}
    assert a.counts == {"complete": 1}


def test_interleaved_frames_in_every_order_pair_by_stamp():
    """Two frames' six messages, per-stream order kept, in every interleaving: both frames complete, each
    with its own values."""
    streams = {p: [(5, p), (6, p)] for p in PARTS}
    sequences = set()
    for order in permutations([p for p in PARTS for _ in range(2)]):
        sequences.add(order)
    for order in sequences:
        a, _ = assembler()
        queues = {p: list(v) for p, v in streams.items()}
        released = []
        for part in order:
            stamp, _ = queues[part].pop(0)
            released += a.offer(stamp, part, (stamp, part))
        assert stamps(released) == [(5, True), (6, True)], order
        for frame in released:
            assert all(v == (frame.stamp, p) for p, v in frame.parts.items())


def test_realtime_catch_up_burst():
    """The sim's catch-up: odom5, reward5, odom6, reward6, state5, state6 (the agent's three parts)."""
    a = FrameAssembler(("state", "reward", "odom"), FakeClock())
    burst = [(5, "odom"), (5, "reward"), (6, "odom"), (6, "reward"), (5, "state"), (6, "state")]
    released = []
    for stamp, part in burst:
        released += a.offer(stamp, part, f"{part}{stamp}")
    assert stamps(released) == [(5, True), (6, True)]
    assert released[0].parts == {"state": "state5", "reward": "reward5", "odom": "odom5"}
    assert released[1].parts == {"state": "state6", "reward": "reward6", "odom": "odom6"}


def test_a_lost_part_releases_its_frame_incomplete_when_a_newer_one_completes():
    a, _ = assembler()
    released = a.offer(1, "target", 1) + a.offer(1, "wind", 1)  # boundary of frame 1 lost
    released += a.offer(2, "target", 2) + a.offer(2, "boundary", 2) + a.offer(2, "wind", 2)
    assert stamps(released) == [(1, False), (2, True)]
    assert released[0].missing(PARTS) == ["boundary"]
    assert a.counts == {"complete": 1, "incomplete": 1, "superseded": 1}


def test_incomplete_frames_only_counted_when_not_kept():
    a, _ = assembler(keep_incomplete=False)
    released = a.offer(1, "target", 1)
    for part in PARTS:
        released += a.offer(2, part, 2)
    assert stamps(released) == [(2, True)]
    assert a.counts["incomplete"] == 1


def test_duplicate_part_keeps_the_first():
    a, _ = assembler()
    a.offer(3, "target", "first")
    assert a.offer(3, "target", "second") == []
    released = a.offer(3, "boundary", 0) + a.offer(3, "wind", 0)
    assert released[0].parts["target"] == "first"
    assert a.counts["duplicate"] == 1


def test_late_part_is_dropped_and_counted():
    a, _ = assembler()
    for part in PARTS:
        a.offer(4, part, 0)
    assert a.offer(4, "wind", 0) == []
    assert a.offer(3, "target", 0) == []
    assert a.counts["late"] == 2
    assert a.open_stamps == []


def test_timeout_releases_incomplete_frame_and_older_ones():
    a, clock = assembler(timeout_s=0.5)
    a.offer(1, "target", 1)
    clock.now = 0.2
    a.offer(2, "target", 2)
    clock.now = 0.49
    assert a.poll() == []
    clock.now = 0.5
    assert stamps(a.poll()) == [(1, False)]
    clock.now = 0.75
    assert stamps(a.poll()) == [(2, False)]
    assert a.counts == {"incomplete": 2, "timed_out": 2}


def test_capacity_bounds_memory_and_evicts_the_oldest():
    a, _ = assembler(capacity=3)
    released = []
    for stamp in range(10):
        released += a.offer(stamp, "target", stamp)
    assert len(a.open_stamps) == 3
    assert a.open_stamps == [7, 8, 9]
    assert stamps(released) == [(s, False) for s in range(7)]
    assert a.counts["evicted"] == 7


def test_stamp_jump_forward_releases_everything_older():
    a, _ = assembler()
    a.offer(10, "target", 0)
    for part in PARTS:
        a.offer(10_000, part, 0)
    assert a.last_released == 10_000
    assert a.offer(10, "boundary", 0) == []
    assert a.counts["late"] == 1


def test_stamp_jump_back_is_late_until_reset():
    a, _ = assembler()
    for part in PARTS:
        a.offer(100, part, 0)
    assert a.offer(0, "target", 0) == []
    a.reset()
    released = []
    for part in PARTS:
        released += a.offer(0, part, 0)
    assert stamps(released) == [(0, True)]


def test_explicit_open_refuses_unknown_frames_and_times_out_from_opening():
    a, clock = assembler(timeout_s=1.0, open_on_part=False)
    a.open(0, timeout_s=30.0)
    assert a.offer(1, "target", 0) == []  # a frame never opened: an answer to nothing
    assert a.counts["unknown"] == 1
    clock.now = 29.0
    assert a.poll() == []
    a.offer(0, "target", 0)
    a.offer(0, "boundary", 0)
    clock.now = 30.0
    assert stamps(a.poll()) == [(0, False)]
    a.open(1)
    clock.now = 31.0
    assert stamps(a.poll()) == [(1, False)]


def test_release_through_closes_a_deadline():
    a, _ = assembler(open_on_part=False)
    a.open(0)
    a.offer(0, "target", 1)
    a.open(1)
    assert stamps(a.release_through(0)) == [(0, False)]
    assert a.open_stamps == [1]


def test_unknown_part_name_is_a_programming_error():
    a, _ = assembler()
    with pytest.raises(KeyError):
        a.offer(0, "state", 0)


# The frame window: stamps far ahead or behind the current frame (hostile, or a restarted sim).
W = 100  # window in stamp units


def feed(a, stamp, parts=PARTS):
    released = []
    for part in parts:
        released += a.offer(stamp, part, (stamp, part))
    return released


def test_one_complete_frame_far_in_the_future_is_dropped_and_the_frames_go_on():
    a, _ = assembler(window_ns=W)
    assert stamps(feed(a, 10)) == [(10, True)]
    assert feed(a, 2**62) == []
    assert stamps(feed(a, 11) + feed(a, 12)) == [(11, True), (12, True)]
    assert a.counts["ahead"] == 3 and a.counts["complete"] == 3 and a.last_released == 12


def test_future_parts_cannot_fill_the_buffer_or_evict_real_frames():
    a, _ = assembler(window_ns=W, capacity=8)
    feed(a, 0)
    for k in range(8):
        assert a.offer(10**9 + k, "target", "hostile") == []
    released = []
    for stamp in (1, 2):  # parts of two real frames interleaved: both must complete
        released += a.offer(stamp, "target", stamp)
    for stamp in (1, 2):
        released += a.offer(stamp, "boundary", stamp) + a.offer(stamp, "wind", stamp)
    assert stamps(released) == [(1, True), (2, True)]
    assert a.open_stamps == [] and a.counts["evicted"] == 0 and a.counts["ahead"] == 8


def test_a_future_frame_opened_before_the_first_release_is_dropped_when_the_window_forms():
    a, _ = assembler(window_ns=W)
    a.offer(10**9, "target", "hostile")  # nothing released yet: no window to judge it by
    assert stamps(feed(a, 0)) == [(0, True)]
    assert a.open_stamps == [] and a.counts["ahead"] == 1


def test_a_restart_is_followed_after_three_frames_and_marks_the_first():
    a, _ = assembler(window_ns=W)
    for stamp in range(5000, 5010):
        feed(a, stamp)
    released = feed(a, 0) + feed(a, 1)
    assert released == [] and a.counts["behind"] == 6
    [first] = feed(a, 2)
    assert (first.stamp, first.complete, first.after_jump) == (2, True, True)
    assert a.jumps == [(5009, 2)] and a.counts["jumped"] == 1
    [nxt] = feed(a, 3)
    assert (nxt.stamp, nxt.after_jump) == (3, False)


def test_a_hostile_first_frame_is_left_once_the_real_frames_complete_three_in_a_row():
    a, _ = assembler(window_ns=W)
    assert stamps(feed(a, 2**40)) == [(2**40, True)]
    assert feed(a, 0) + feed(a, 1) == []
    assert stamps(feed(a, 2)) == [(2, True)]
    assert a.last_released == 2 and a.jumps == [(2**40, 2)]


def test_outside_frames_interleaved_with_live_frames_never_take_over():
    """Two timelines (a second sim): the live one keeps releasing, so the other never completes a run."""
    a, _ = assembler(window_ns=W)
    feed(a, 0)
    for k in range(1, 20):
        assert stamps(feed(a, k)) == [(k, True)]
        assert feed(a, 10**6 + k) == []
    assert a.jumps == [] and a.last_released == 19


def test_outside_frames_far_apart_do_not_make_a_run():
    a, _ = assembler(window_ns=W)
    feed(a, 0)
    for k in range(1, 6):
        assert feed(a, k * 10**6) == []  # each is complete, but none within the window of the one before
    assert a.jumps == [] and a.counts["ahead"] == 15


def test_a_stalled_node_catches_up_by_following_the_current_frames():
    """A node stopped for 5 s of frames at 40 Hz: its backlog is released, then it follows the live stamps."""
    a, _ = assembler(window_ns=2_000)  # stamps in ms here: the window is 2 s
    for k in range(10):
        feed(a, 25 * k)
    backlog = [f.stamp for k in range(10, 14) for f in feed(a, 25 * k)]
    live = [f for k in range(210, 216) for f in feed(a, 25 * k)]
    assert backlog == [250, 275, 300, 325]
    assert [(f.stamp, f.after_jump) for f in live] == [(25 * 212, True), (25 * 213, False), (25 * 214, False),
                                                      (25 * 215, False)]


def test_a_restart_takes_the_new_worlds_frames_that_came_before_the_news_of_it():
    """Told of a new world (``restart``), the assembler offers again what it kept outside the window: the
    new world's first frames, complete or not, arrived before the news and go out, oldest first."""
    a, _ = assembler(window_ns=W)
    for stamp in range(5000, 5010):
        feed(a, stamp)
    assert feed(a, 0) + feed(a, 1) == []  # complete, but behind the old world's window
    assert a.offer(2, "target", "t2") + a.offer(2, "wind", "w2") == []
    released = a.restart()
    assert stamps(released) == [(0, True), (1, True)]
    assert a.open_stamps == [2] and a.jumps == []
    [frame2] = a.offer(2, "boundary", "b2")
    assert frame2.parts == {"target": "t2", "boundary": "b2", "wind": "w2"} and not frame2.after_jump
    assert stamps(feed(a, 3)) == [(3, True)]


def test_a_restart_with_nothing_kept_outside_releases_nothing_and_forgets_the_old_frames():
    a, _ = assembler(window_ns=W)
    feed(a, 5000)
    a.offer(5001, "target", 0)
    assert a.restart() == []
    assert a.open_stamps == [] and a.last_released is None
    assert stamps(feed(a, 0)) == [(0, True)]


def test_a_restart_forgets_what_was_kept_ahead_of_the_window():
    """A frame far ahead (hostile, or a stale sim's) is not the restarted world's, which counts from its start."""
    a, _ = assembler(window_ns=W)
    for stamp in range(5000, 5010):
        feed(a, stamp)
    feed(a, 10**9)  # complete, far ahead
    a.offer(10**9 + 1, "target", 0)
    a.offer(1, "wind", "w1")  # behind: the new world's
    assert a.restart() == []
    assert a.open_stamps == [1]
    assert stamps(feed(a, 1, ("target", "boundary"))) == [(1, True)]


def test_offer_counted_names_the_topic_of_a_part_dropped_outside_the_window():
    from sail_common.frames import WINDOW_FAULTS, offer_counted

    assembler = FrameAssembler(("a",), lambda: 0.0, window_ns=10)
    drops = []
    drop = lambda topic, fault: drops.append((topic, fault))  # noqa: E731
    assert [f.stamp for f in offer_counted(assembler, 100, "a", 1, drop, "t/a")] == [100]
    assert offer_counted(assembler, 200, "a", 2, drop, "t/far") == []
    assert offer_counted(assembler, 50, "a", 3, drop, "t/old") == []
    assert [f.stamp for f in offer_counted(assembler, 105, "a", 4, drop, "t/a")] == [105]
    assert drops == [("t/far", WINDOW_FAULTS["ahead"]), ("t/old", WINDOW_FAULTS["behind"])]
