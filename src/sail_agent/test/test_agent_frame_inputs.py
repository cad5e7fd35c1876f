"""FrameInputs without DDS: each boat's state, reward and odom paired by stamp, on an injected clock."""

from collections import Counter
import itertools
import math

from agent_toy import ManualClock, stamp
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from sail_agent.core import STRAIGHT, TURN_LEFT, TURN_RIGHT, FrameInputs
from sail_agent.core.frame_inputs import mispaired
from sail_common.frames import Frame

BOATS = ("teacher", "robot1", "robot2")
D = 4
W = math.radians(40.0)  # the turn rate of these tests' world
TIMEOUT_S = 0.5


def make(boats=BOATS, turn_rate=W):
    faults = Counter()
    clock = ManualClock()
    inputs = FrameInputs(boats, D, turn_rate, clock, TIMEOUT_S,
                         lambda topic, fault: faults.update([f"{topic}:{fault}"]))
    return inputs, faults, clock


def state_of(boat: int, k: int) -> np.ndarray:
    return np.array([boat, k, 0.5, -1.0])


def reward_of(boat: int, k: int) -> float:
    return 10.0 * k + boat


def yaw_of(boat: int, k: int) -> float:
    return (W, 0.0, -W)[(boat + k) % 3]


def send(inputs, boat: int, kind: str, k: int) -> list:
    """Offer boat ``boat``'s ``kind`` message of frame ``k``; its values name the boat and the frame."""
    if kind == "state":
        return inputs.state(boat, stamp(k), state_of(boat, k))
    if kind == "reward":
        return inputs.reward(boat, stamp(k), reward_of(boat, k))
    return inputs.odom(boat, stamp(k), yaw_of(boat, k))


def assert_whole(frame, k: int, n_boats: int = 3) -> None:
    """``frame`` is frame ``k`` with every boat's own values of that frame."""
    assert frame.stamp == stamp(k)
    assert frame.present.tolist() == [True] * n_boats
    np.testing.assert_array_equal(frame.states, [state_of(b, k) for b in range(n_boats)])
    np.testing.assert_array_equal(frame.rewards, [reward_of(b, k) for b in range(n_boats)])
    assert frame.applied.tolist() == [(TURN_LEFT, STRAIGHT, TURN_RIGHT)[(b + k) % 3] for b in range(n_boats)]


def test_every_order_of_arrival_gives_the_one_whole_frame():
    parts = [(b, kind) for b in range(2) for kind in ("state", "reward", "odom")]
    for order in itertools.permutations(parts):
        inputs, faults, _ = make(BOATS[:2])
        released = []
        for b, kind in order:
            assert not released, "released before its last part"
            released += send(inputs, b, kind, 7)
        assert len(released) == 1 and not faults
        assert_whole(released[0], 7, n_boats=2)


@settings(max_examples=200, deadline=None)
@given(st.randoms(use_true_random=False))
def test_interleaved_streams_give_every_frame_whole_and_in_order(random):
    """Any interleaving of the nine streams, each in order, over four frames."""
    queues = [[(b, kind, k) for k in range(4)] for b in range(3) for kind in ("state", "reward", "odom")]
    inputs, faults, _ = make()
    released = []
    while any(queues):
        queue = random.choice([q for q in queues if q])
        released += send(inputs, *queue.pop(0))
    assert [f.stamp for f in released] == [stamp(k) for k in range(4)] and not faults
    for k, frame in enumerate(released):
        assert_whole(frame, k)


def test_a_realtime_burst_steps_each_frame_with_its_own_state():
    """odom 5, reward 5, odom 6, reward 6, state 5, state 6: perception is a frame behind the sim."""
    inputs, faults, _ = make()
    released = []
    for kind, k in [("odom", 5), ("reward", 5), ("odom", 6), ("reward", 6), ("state", 5), ("state", 6)]:
        for b in range(3):
            released += send(inputs, b, kind, k)
    assert [f.stamp for f in released] == [stamp(5), stamp(6)] and not faults
    assert_whole(released[0], 5)
    assert_whole(released[1], 6)


def test_a_lost_message_costs_its_boat_that_frame_only():
    inputs, faults, _ = make()
    released = []
    for k in range(5, 8):
        for b in range(3):
            for kind in ("state", "reward", "odom"):
                if (k, b, kind) != (5, 1, "reward"):
                    released += send(inputs, b, kind, k)
    assert [f.stamp for f in released] == [stamp(5), stamp(6), stamp(7)]
    lost = released[0]
    assert lost.present.tolist() == [True, False, True]
    np.testing.assert_array_equal(lost.states[1], np.zeros(D))
    assert lost.rewards[1] == 0.0 and lost.applied[1] == STRAIGHT
    np.testing.assert_array_equal(lost.states[[0, 2]], [state_of(0, 5), state_of(2, 5)])
    assert_whole(released[1], 6)
    assert_whole(released[2], 7)
    assert faults == {"frame:went on without robot1": 1}
    # The lost message arriving after all is late: dropped and counted, it pairs with nothing.
    assert send(inputs, 1, "reward", 5) == []
    assert faults == {"frame:went on without robot1": 1, "robot1/reward:late": 1}


def test_duplicates_are_dropped_and_the_first_counts():
    inputs, faults, _ = make()
    send(inputs, 0, "state", 3)
    assert inputs.state(0, stamp(3), np.full(D, 9.0)) == []
    released = []
    for b in range(3):
        for kind in ("state", "reward", "odom"):
            if (b, kind) != (0, "state"):
                released += send(inputs, b, kind, 3)
    assert_whole(released[0], 3)
    assert faults == {"teacher/state:duplicate": 1}


def test_a_silent_boat_times_out_on_the_injected_clock():
    inputs, faults, clock = make()
    for b in (0, 1):
        for kind in ("state", "reward", "odom"):
            assert send(inputs, b, kind, 2) == []
    clock.now = TIMEOUT_S - 0.001
    assert inputs.poll() == []
    clock.now = TIMEOUT_S
    (frame,) = inputs.poll()
    assert frame.stamp == stamp(2) and frame.present.tolist() == [True, True, False]
    assert faults == {"frame:went on without robot2": 1}
    assert inputs.poll() == []
    assert send(inputs, 2, "odom", 2) == []
    assert faults["robot2/odom:late"] == 1


@pytest.mark.parametrize("kind, bad, fault", [
    ("state", np.zeros(D + 3), "robot1/state:7 values, expected 4"),
    ("state", np.array([0.0, np.nan, 0.0, 0.0]), "robot1/state:non-finite value"),
    ("reward", math.inf, "robot1/reward:non-finite reward"),
    ("odom", math.nan, "robot1/odom:non-finite yaw rate"),
])
def test_a_malformed_message_completes_its_frame_without_its_boat(kind, bad, fault):
    inputs, faults, _ = make()
    released = []
    for b in range(3):
        for k in ("state", "reward", "odom"):
            if (b, k) == (1, kind):
                released += getattr(inputs, kind)(1, stamp(4), bad)
            else:
                released += send(inputs, b, k, 4)
    (frame,) = released  # complete at once: no timeout, no newer frame needed
    assert frame.present.tolist() == [True, False, True]
    assert faults == {fault: 1, "frame:went on without robot1": 1}


def test_a_fault_found_in_the_message_is_counted_with_its_own_words():
    inputs, faults, _ = make()
    inputs.reward(2, stamp(0), 0.0, fault="fields [('x', 1)], expected [('reward', 1)] of float32")
    assert faults == {"robot2/reward:fields [('x', 1)], expected [('reward', 1)] of float32": 1}


@pytest.mark.parametrize("rate_hz", [40.0, 20.0])
def test_the_teachers_turns_are_read_with_the_worlds_turn_rate(rate_hz):
    w = math.radians(1.0) * rate_hz  # one degree per frame
    inputs, _, _ = make(BOATS[:1], turn_rate=w)
    actions = []
    for k, yaw in enumerate([w, -w, 0.0, 0.99 * w]):
        inputs.state(0, stamp(k), np.zeros(D))
        inputs.reward(0, stamp(k), 0.0)
        (frame,) = inputs.odom(0, stamp(k), yaw)
        actions.append(int(frame.applied[0]))
    assert actions == [TURN_LEFT, TURN_RIGHT, STRAIGHT, TURN_LEFT]


def test_a_part_whose_own_stamp_is_not_its_frames_is_mispaired():
    parts = {(0, "state"): (stamp(1), np.zeros(D)), (0, "reward"): (stamp(1), 0.0)}
    assert not mispaired(Frame(stamp(1), parts, False))
    assert mispaired(Frame(stamp(1), {**parts, (0, "odom"): (stamp(2), STRAIGHT)}, True))


def whole_frame(inputs, k: int) -> list:
    released = []
    for boat in range(len(BOATS)):
        for kind in ("state", "reward", "odom"):
            released += send(inputs, boat, kind, k)
    return released


def test_one_odom_stamped_far_in_the_future_is_dropped_and_both_robots_go_on():
    inputs, faults, _ = make()
    assert [f.stamp for f in whole_frame(inputs, 1)] == [stamp(1)]
    assert inputs.odom(1, stamp(40 * 2**30), 0.0) == []
    released = whole_frame(inputs, 2) + whole_frame(inputs, 3)
    assert [(f.stamp, bool(f.present.all())) for f in released] == [(stamp(2), True), (stamp(3), True)]
    assert faults == {"robot1/odom:stamp far ahead": 1}


def test_states_of_a_stalled_perception_node_never_pair_with_newer_frames():
    """robot1's perception stops for 8 frames, which go on without it; its stale states then come at once
    and are dropped as late, and the next whole frame has every boat again."""
    inputs, faults, clock = make()
    whole_frame(inputs, 0)
    released = []
    for k in range(1, 9):
        for boat in range(3):
            for kind in ("state", "reward", "odom"):
                if (boat, kind) != (1, "state"):
                    released += send(inputs, boat, kind, k)
        clock.now += TIMEOUT_S
        released += inputs.poll()
    for k in range(1, 9):
        released += send(inputs, 1, "state", k)
    released += whole_frame(inputs, 9)
    assert [f.stamp // stamp(1) for f in released] == list(range(1, 10))
    for f in released[:-1]:
        assert f.present.tolist() == [True, False, True]
    assert released[-1].present.all() and released[-1].states[1, 1] == 9
    assert faults["robot1/state:late"] == 8 and faults["frame:mispaired"] == 0


def test_a_restart_is_followed_and_its_first_frame_is_marked():
    inputs, faults, _ = make()
    for k in range(500, 505):
        whole_frame(inputs, k)
    released = whole_frame(inputs, 0) + whole_frame(inputs, 1) + whole_frame(inputs, 2) + whole_frame(inputs, 3)
    assert [(f.stamp, f.after_jump) for f in released] == [(stamp(2), True), (stamp(3), False)]
    assert bool(released[0].present.all())
    assert faults["teacher/state:stamp far behind"] == 3  # frames 0 and 1, and 2 until it confirmed the jump


def test_a_restart_hands_back_the_new_sims_frame_whose_parts_came_before_the_news():
    """The restarted sim's frame 0: its rewards and odoms came before its world description (kept, far behind
    the old frames); told of the restart, the inputs take them, and the states complete the frame."""
    inputs, faults, _ = make()
    for k in range(500, 505):
        whole_frame(inputs, k)
    early = [f for boat in range(len(BOATS)) for kind in ("reward", "odom") for f in send(inputs, boat, kind, 0)]
    assert early == [] and inputs.restart() == []
    released = [f for boat in range(len(BOATS)) for f in send(inputs, boat, "state", 0)]
    assert [(f.stamp, f.after_jump, bool(f.present.all())) for f in released] == [(stamp(0), False, True)]
    assert released[0].rewards.tolist() == [reward_of(b, 0) for b in range(len(BOATS))]
