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
