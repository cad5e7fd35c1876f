"""sail_common.summary.Summary on an injected clock (counts per kind, one line per interval), and a node's
FaultCounter warning through one."""

from rclpy.node import Node
from sail_common.faults import FaultCounter
from sail_common.summary import Summary

LATE = "dropped a message on robot2/cmd_vel: late answer (its frame was stepped)"
GIVEN_UP = "realtime: frame given up (the sim fell behind)"


class Clock:
    def __init__(self):
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def summary(every_s: float = 10.0) -> tuple[Summary, Clock, list[str]]:
    clock, lines = Clock(), []
    return Summary(every_s, clock, lines.append), clock, lines


def test_the_first_event_is_said_at_once_as_its_phrase():
    s, _, lines = summary()
    s.add(LATE)
    assert lines == [LATE] and s.pending == {}


def test_a_burst_is_one_line_per_interval_with_counts_per_kind_in_the_order_they_came():
    s, clock, lines = summary()
    start = clock.now
    s.add(LATE)  # said at once
    for frame in range(1, 400):  # 10 s at 40 frames/s: a late answer every frame, a frame given up now and then
        clock.now = start + frame * 0.025
        s.add(LATE)
        if frame % 40 == 0:
            s.add(GIVEN_UP, 2)
        s.tick()
    assert lines == [LATE] and s.pending == {LATE: 399, GIVEN_UP: 18}
    clock.now = start + 10.0  # 10 s since the first line
    s.add(LATE)
    assert lines == [LATE, f"in the last 10 s: 400 x {LATE}; 18 x {GIVEN_UP}"] and s.pending == {}


def test_the_tail_of_a_burst_is_said_by_the_tick_once_the_interval_has_passed():
    s, clock, lines = summary()
    s.add(GIVEN_UP)
    clock.now += 2.0
    s.add(GIVEN_UP, 3)
    for _ in range(7):
        clock.now += 1.0
        s.tick()
    assert lines == [GIVEN_UP]  # 9 s since the line
    clock.now += 1.0
    s.tick()
    assert lines == [GIVEN_UP, f"in the last 8 s: 3 x {GIVEN_UP}"]
    for _ in range(30):  # quiet: nothing more to say
        clock.now += 1.0
        s.tick()
    assert len(lines) == 2


def test_an_event_after_a_quiet_interval_is_said_at_once_again():
    s, clock, lines = summary()
    s.add(LATE)
    clock.now += 60.0
    s.add(GIVEN_UP)
    assert lines == [LATE, GIVEN_UP]


def test_no_events_say_nothing_and_a_single_late_event_reads_as_its_phrase():
    s, clock, lines = summary()
    s.add(LATE, 0)
    s.tick()
    assert lines == [] and s.pending == {}
    s.add(LATE)
    clock.now += 4.0
    s.add(GIVEN_UP)
    clock.now += 6.0
    s.tick()
    assert lines == [LATE, f"in the last 6 s: {GIVEN_UP}"]


def test_a_minute_of_events_every_frame_is_at_most_a_line_per_interval():
    s, clock, lines = summary()
    start = clock.now
    for frame in range(60 * 40):
        clock.now = start + frame * 0.025
        s.add(LATE)
    assert len(lines) == 6  # at 0 s, 10 s, ..., 50 s
    assert sum(int(line.split(": ", 1)[1].split(" x ")[0]) for line in lines[1:]) + 1 + s.pending[LATE] == 60 * 40


def test_a_fault_counter_counts_every_drop_and_warns_through_its_summary(ros_context):
    node = Node("faulty", context=ros_context)
    faults = FaultCounter(node)
    for _ in range(1000):
        faults.drop("/a/odom", "non-finite position")
    assert faults.counts == {"/a/odom:non-finite position": 1000}
    assert faults.summary.pending == {"dropped a message on /a/odom: non-finite position": 999}  # the first said
