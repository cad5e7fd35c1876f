"""The sim's answers and stepping decisions (sail_sim.core.answers, .stepping) on an injected clock, no DDS."""

import pytest
from sail_sim.core import Answers, Lockstep, Pacing, RealtimeSchedule
from sail_sim.core.answers import ANSWER, COMMAND, DUPLICATE, LATE, UNANSWERED, UNKNOWN

PERIOD_NS = 25_000_000  # 40 frames/s


def stamp(k: int) -> int:
    return k * PERIOD_NS


class FakeClock:
    def __init__(self):
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


def counts(answers: Answers, kind: str) -> list[int]:
    return answers.counts[kind].tolist()


@pytest.fixture
def clock():
    return FakeClock()


@pytest.fixture
def lockstep(clock):
    """Boats 0 and 1 awaited, boat 2 not; frame 0 waits 30 s, later frames 1 s."""
    return Answers(3, [0, 1], clock, timeout_s=1.0, first_timeout_s=30.0)


def test_a_frame_completes_with_the_last_awaited_answer_and_the_commands_apply(lockstep):
    lockstep.open(stamp(0))
    assert lockstep.offer(0, stamp(0), 0.25) == (ANSWER, [])
    outcome, frames = lockstep.offer(1, stamp(0), -0.5)
    assert outcome == ANSWER and [(f.stamp, f.complete, f.parts) for f in frames] == [(0, True, {0: 0.25, 1: -0.5})]
    assert lockstep.commands.tolist() == [0.25, -0.5, 0.0]
    assert all(counts(lockstep, kind) == [0, 0, 0] for kind in (LATE, UNKNOWN, DUPLICATE, UNANSWERED))


def test_an_answer_to_a_stepped_frame_is_late_dropped_and_counted(lockstep):
    lockstep.open(stamp(0))
    lockstep.offer(0, stamp(0), 0.25)
    assert lockstep.offer(1, stamp(0), 0.5)[1]  # frame 0 complete: stepped
    lockstep.close(stamp(0))
    lockstep.open(stamp(1))
    lockstep.offer(0, stamp(1), 0.75)
    assert lockstep.offer(1, stamp(0) - 1, 9.0) == (LATE, [])  # older than frame 0
    assert counts(lockstep, LATE) == [0, 1, 0]
    assert lockstep.commands.tolist() == [0.75, 0.5, 0.0]  # boat 1 keeps its answer to frame 0
    assert lockstep.offer(1, stamp(1), 0.125)[1][0].stamp == stamp(1)  # frame 1 still completes


def test_an_answer_to_a_frame_never_published_is_unknown_and_does_not_answer(lockstep):
    lockstep.open(stamp(0))
    assert lockstep.offer(0, stamp(1), 1.0) == (UNKNOWN, [])  # the next frame, not published yet
    assert lockstep.offer(0, stamp(0) + 1, 1.0) == (UNKNOWN, [])  # between frames
    assert lockstep.offer(2, stamp(7), 1.0) == (UNKNOWN, [])  # a boat not awaited is judged the same
    assert counts(lockstep, UNKNOWN) == [2, 0, 1] and lockstep.commands.tolist() == [0.0, 0.0, 0.0]
    lockstep.offer(0, stamp(0), 0.5)
    assert lockstep.offer(1, stamp(0), 0.5)[1]  # frame 0 still completes with the real answers


def test_before_the_first_frame_every_answer_is_unknown(lockstep):
    assert lockstep.offer(0, stamp(0), 1.0) == (UNKNOWN, [])
    assert counts(lockstep, UNKNOWN) == [1, 0, 0]


def test_a_second_answer_to_one_frame_is_a_duplicate_and_replaces_the_first(lockstep):
    lockstep.open(stamp(0))
    lockstep.offer(0, stamp(0), 0.25)
    assert lockstep.offer(0, stamp(0), -1.0) == (DUPLICATE, [])
    assert counts(lockstep, DUPLICATE) == [1, 0, 0] and lockstep.commands[0] == -1.0
    lockstep.offer(1, stamp(0), 0.0)
    lockstep.close(stamp(0))
    lockstep.open(stamp(1))
    assert lockstep.offer(1, stamp(0), 2.0) == (LATE, [])  # after the step any answer to frame 0 is late
    assert counts(lockstep, DUPLICATE) == [1, 0, 0] and counts(lockstep, LATE) == [0, 1, 0]


def test_a_timed_out_frame_steps_without_the_missing_boat_and_counts_it(lockstep, clock):
    steps = Lockstep(lockstep, 30.0, clock)
    lockstep.open(stamp(0))
    lockstep.offer(0, stamp(0), 0.25)
    clock.now_s = 129.999  # frame 0 has the start timeout
    assert steps.timed_out() == [] and steps.timeouts == 0
    clock.now_s = 130.0
    [frame] = steps.timed_out()
    assert (frame.stamp, frame.complete, frame.missing(lockstep.awaited)) == (stamp(0), False, [1])
    assert steps.timeouts == 1 and counts(lockstep, UNANSWERED) == [0, 1, 0]
    lockstep.close(stamp(0))
    lockstep.open(stamp(1))
    clock.now_s = 130.999  # later frames have the frame timeout
    assert steps.timed_out() == []
    clock.now_s = 131.0
    [frame] = steps.timed_out()
    assert frame.missing(lockstep.awaited) == [0, 1]
    assert steps.timeouts == 2 and counts(lockstep, UNANSWERED) == [1, 2, 1]  # boat 2 missed frame 0 (closed)
    assert lockstep.offer(1, stamp(1), 0.5) == (LATE, [])  # its answer after the timeout is late
    assert lockstep.commands.tolist() == [0.25, 0.0, 0.0]


def test_a_boat_not_awaited_answers_without_holding_the_frame(lockstep):
    lockstep.open(stamp(0))
    assert lockstep.offer(2, stamp(0), 0.5) == (ANSWER, [])
    lockstep.offer(0, stamp(0), 0.0)
    assert lockstep.offer(1, stamp(0), 0.0)[1]
    lockstep.close(stamp(0))
    lockstep.open(stamp(1))
    lockstep.offer(0, stamp(1), 0.0)
    assert lockstep.offer(1, stamp(1), 0.0)[1]  # complete without boat 2
    lockstep.close(stamp(1))
    assert counts(lockstep, UNANSWERED) == [0, 0, 1] and lockstep.commands[2] == 0.5


def test_realtime_counts_the_frames_each_boat_left_unanswered(clock):
    answers = Answers(2, [], clock)
    for k in range(5):
        answers.open(stamp(k))
        if k % 2 == 0:
            assert answers.offer(0, stamp(k), 0.1 * k) == (ANSWER, [])  # never completes: realtime steps on time
        if k == 3:
            answers.offer(1, stamp(k), -0.5)
        answers.close(stamp(k))
    assert counts(answers, UNANSWERED) == [2, 4] and answers.commands.tolist() == pytest.approx([0.4, -0.5])
    answers.open(stamp(5))
    assert answers.offer(0, stamp(4), 1.0) == (LATE, []) and answers.offer(1, stamp(4), 1.0) == (LATE, [])
    assert counts(answers, LATE) == [1, 1] and counts(answers, DUPLICATE) == [0, 0]


def test_realtime_a_frame_every_boat_answered_still_takes_duplicates_as_duplicates(clock):
    answers = Answers(2, [], clock)
    answers.open(stamp(0))
    answers.offer(0, stamp(0), 0.0)
    answers.offer(1, stamp(0), 0.0)
    assert answers.offer(1, stamp(0), 1.0) == (DUPLICATE, [])
    answers.close(stamp(0))
    assert counts(answers, UNANSWERED) == [0, 0] and counts(answers, DUPLICATE) == [0, 1]


def test_a_plain_twist_answers_the_newest_frame_once_then_only_commands(clock):
    answers = Answers(2, [0, 1], clock, twist_boats=[1], timeout_s=1.0)
    assert answers.offer_twist(1, 0.5) == (COMMAND, [])  # before the first frame: a command, no answer
    answers.open(stamp(0))
    answers.offer(0, stamp(0), 0.0)
    outcome, frames = answers.offer_twist(1, 0.25)
    assert outcome == ANSWER and frames[0].complete and frames[0].parts == {0: 0.0, 1: 0.25}
    answers.close(stamp(0))
    answers.open(stamp(1))
    assert answers.offer_twist(1, -0.25) == (ANSWER, [])
    assert answers.offer_twist(1, -0.75) == (COMMAND, [])  # the newest key state, not a second answer
    assert answers.commands.tolist() == [0.0, -0.75]
    assert all(counts(answers, kind) == [0, 0] for kind in (LATE, UNKNOWN, DUPLICATE))


def test_lockstep_starts_when_ready_or_after_the_start_timeout(lockstep, clock):
    steps = Lockstep(lockstep, 30.0, clock)
    assert not steps.start_due(["b"])
    clock.now_s = 129.9
    assert not steps.start_due(["b"])
    clock.now_s = 130.0
    assert steps.start_due(["b"]) and steps.started
    assert not steps.start_due([])  # once only
    ready = Lockstep(lockstep, 30.0, clock)
    assert ready.start_due([])


def test_realtime_schedule_steps_every_frame_due_and_gives_up_beyond_the_catch_up(clock):
    schedule = RealtimeSchedule(40.0, clock, max_catch_up_frames=8)
    assert schedule.due(0) == 0
    clock.now_s = 100.0 + 0.0251
    assert schedule.due(0) == 1 and schedule.late_frames == 0
    clock.now_s = 100.0 + 0.1001  # three more frames due at once: two of them late
    assert schedule.due(1) == 3 and schedule.late_frames == 2
    clock.now_s = 100.0 + 0.6001  # 20 frames due: 8 stepped (7 late), 12 given up
    assert schedule.due(4) == 8 and (schedule.late_frames, schedule.given_up_frames) == (9, 12)
    clock.now_s = 100.0 + 0.6251  # back on schedule after giving up
    assert schedule.due(12) == 1 and (schedule.late_frames, schedule.given_up_frames) == (9, 12)


def test_pacing_holds_a_frame_until_each_pacer_has_taken_the_frame_a_window_before(clock):
    pacing = Pacing(["rec", "view"], window_frames=5, timeout_s=1.0, clock=clock)
    assert [pacing.may_publish(f) for f in range(6)] == [True] * 5 + [False]  # frame 5 needs frame 0 taken
    assert pacing.behind(5) == ["rec", "view"]
    pacing.report("rec", 0)
    assert (pacing.may_publish(5), pacing.behind(5)) == (False, ["view"])
    pacing.report("view", 3)
    pacing.report("view", 1)  # an older report never takes progress back
    assert [pacing.may_publish(f) for f in (5, 6)] == [True, False]
    pacing.report("rec", 3)
    assert [pacing.may_publish(f) for f in (6, 7, 8, 9)] == [True, True, True, False]
    assert pacing.timeouts == 0


def test_a_silent_pacer_is_passed_over_after_the_timeout_until_it_catches_up(clock):
    pacing = Pacing(["rec"], window_frames=2, timeout_s=1.0, clock=clock)
    assert [pacing.may_publish(f) for f in range(3)] == [True, True, False]
    clock.now_s += 0.999
    assert pacing.may_publish(2) is False
    clock.now_s += 0.001
    assert (pacing.may_publish(2), pacing.timeouts) == (True, 1)
    assert [pacing.may_publish(f) for f in range(3, 10)] == [True] * 7  # passed over: frames go on
    pacing.report("rec", 6)  # still further behind frame 9 than the window: still passed over
    assert pacing.may_publish(10) is True
    pacing.report("rec", 8)  # caught up: it paces again
    assert pacing.may_publish(11) is False
    clock.now_s += 0.5
    pacing.report("rec", 9)
    assert pacing.may_publish(12) is False  # a new frame held: its own timeout starts
    clock.now_s += 0.999
    assert (pacing.may_publish(12), pacing.timeouts) == (False, 1)


def test_pacing_refuses_a_window_below_one_frame(clock):
    with pytest.raises(ValueError, match="window_frames must be at least 1"):
        Pacing(["rec"], window_frames=0, timeout_s=1.0, clock=clock)
