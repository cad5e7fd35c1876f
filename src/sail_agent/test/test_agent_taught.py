"""Robots the teacher took over (``SharedAgent.step(..., taught=)``): their transitions are the teacher's, with the
action applied. Worked frames for the dqfd learner's demonstrations and the paper learner's Q update, the
checks of the mask, and a run without a mask left exactly as it was; the teacher's offers taken in ANCHOR only
(``take_teacher_actions``), and the takeover records paired with the frames (``FrameInputs``' takeover part)."""

from __future__ import annotations

from collections import Counter
import math

from agent_toy import ManualClock, RingWorld, in_paper_world, stamp
import numpy as np
import pytest
from sail_agent.core import (
    NO_TEACHER,
    STRAIGHT,
    TURN_LEFT,
    TURN_RIGHT,
    AgentConfig,
    Discretiser,
    FrameInputs,
    InvalidInput,
    Phase,
    SharedAgent,
    take_teacher_actions,
)

BOATS = ["teacher", "robot1", "robot2"]
BC = in_paper_world(AgentConfig(m=4, seed=5, learner="dqfd", td_weight=0.0, demo_loss="cross_entropy",
                                hidden_units=4, batch_size=4, pretrain_updates=3, train_every_steps=2,
                                target_update_updates=3, replay_capacity=50, teach_rounds=1, anchor_steps=60,
                                total_steps=400, measure_every_steps=50))
DQFD_TD = in_paper_world(AgentConfig(**{**BC.as_dict(), "td_weight": 1.0, "demo_loss": "margin"}))
S0 = np.array([[0.5, -1.25], [1.0, 2.0], [-3.0, 0.25]])
S1 = np.array([[0.75, -1.0], [1.5, 2.5], [-2.5, 0.125]])


def anchored_agent(config: AgentConfig = BC, state_size: int = 2) -> SharedAgent:
    """An agent already in ANCHOR (the teacher anchored, the robots sailing), before any frame."""
    agent = SharedAgent(config, BOATS, ["teacher"], state_size)
    agent.schedule.phase = Phase.ANCHOR
    return agent


def rows(replay) -> tuple[np.ndarray, ...]:
    """(states, actions, rewards, next states) of the transitions a replay holds, oldest first."""
    state = replay.state("r")
    return state["r_states"], state["r_actions"], state["r_rewards"], state["r_next"]


# --- the dqfd learner: demonstrations --------------------------------------------------------------------------


def test_a_taught_robot_adds_its_transition_with_the_applied_action_to_the_demonstrations():
    agent = anchored_agent()
    first = agent.step(S0, [0.0, 0.0, 0.0], [STRAIGHT, STRAIGHT, STRAIGHT])
    assert first.actions.tolist() == [STRAIGHT, STRAIGHT, STRAIGHT]  # before pre-training the robots go straight
    assert len(agent.learner_step.demos) == 0
    rewards = [0.0, 1000.0, -1.0]
    decision = agent.step(S1, rewards, [STRAIGHT, TURN_LEFT, TURN_RIGHT], taught=[False, True, False])
    demos = agent.learner_step.demos
    assert len(demos) == 1 and len(agent.learner_step.robots) == 0
    states, actions, stored_rewards, nexts = rows(demos)
    np.testing.assert_array_equal(states, S0[1:2].astype(np.float32))
    assert actions.tolist() == [TURN_LEFT]  # what the teacher applied, not the robot's own choice (straight)
    assert stored_rewards.tolist() == [1000.0 * BC.reward_scale]
    np.testing.assert_array_equal(nexts, S1[1:2].astype(np.float32))
    # the taught robot keeps the teacher's action; the other chooses its own (straight before pre-training)
    assert decision.actions.tolist() == [STRAIGHT, TURN_LEFT, STRAIGHT]


def test_each_taught_frame_adds_one_demonstration_and_untaught_frames_none():
    agent = anchored_agent()
    rng = np.random.default_rng(3)
    states = rng.normal(size=(8, 3, 2))
    agent.step(states[0], np.zeros(3), np.ones(3, dtype=np.int64))
    masks = [[False, True, True], [False, False, False], [False, False, True], [False, True, False],
             [False, True, True], [False, False, False], [False, False, True]]
    expected = []
    for k, taught in enumerate(masks, start=1):
        applied = np.array([STRAIGHT, (k % 3), ((k + 1) % 3)])
        rewards = np.array([0.0, -1.0 * k, 2.0 * k])
        agent.step(states[k], rewards, applied, taught=taught)
        expected += [(states[k - 1, b], applied[b], rewards[b] * BC.reward_scale, states[k, b])
                     for b in range(3) if taught[b]]
    got = rows(agent.learner_step.demos)
    assert len(agent.learner_step.demos) == len(expected) == 7
    for column, values in enumerate(zip(*expected, strict=True)):
        np.testing.assert_array_equal(got[column], np.array(values, dtype=got[column].dtype), err_msg=str(column))
    assert len(agent.learner_step.robots) == 0  # td_weight 0: the robots' own transitions are not kept


def test_with_the_td_term_a_taught_robot_goes_to_the_demonstrations_and_an_untaught_one_to_the_robots():
    agent = anchored_agent(DQFD_TD)
    agent.step(S0, [0.0, 0.0, 0.0], [STRAIGHT, STRAIGHT, STRAIGHT])
    agent.step(S1, [0.0, 5.0, 7.0], [STRAIGHT, TURN_RIGHT, TURN_LEFT], taught=[False, False, True])
    d_states, d_actions, d_rewards, _ = rows(agent.learner_step.demos)
    r_states, r_actions, r_rewards, _ = rows(agent.learner_step.robots)
    np.testing.assert_array_equal(d_states, S0[2:3].astype(np.float32))
    assert d_actions.tolist() == [TURN_LEFT] and d_rewards.tolist() == [7.0 * DQFD_TD.reward_scale]
    np.testing.assert_array_equal(r_states, S0[1:2].astype(np.float32))
    assert r_actions.tolist() == [STRAIGHT]  # robot1's own choice, not the applied right turn
    assert r_rewards.tolist() == [5.0 * DQFD_TD.reward_scale]


def test_the_teacher_or_an_absent_boat_in_the_mask_changes_nothing():
    marked, plain = anchored_agent(), anchored_agent()
    present = [True, True, False]
    for agent, masks in ((marked, ([True, False, True], [True, False, False])), (plain, (None, None))):
        agent.step(S0, [0.0, 0.0, 0.0], [STRAIGHT, STRAIGHT, STRAIGHT])
        agent.step(S1, [0.0, 4.0, np.nan], [TURN_LEFT, TURN_RIGHT, 7], present=present, taught=masks[0])
        agent.step(S0, [0.0, 4.0, 0.0], [TURN_RIGHT, TURN_LEFT, STRAIGHT], taught=masks[1])
    assert len(marked.learner_step.demos) == 0
    assert marked.checkpoint_bytes() == plain.checkpoint_bytes()
    # in TEACH the teacher's transitions are demonstrations anyway: marking it adds nothing
    marked, plain = SharedAgent(BC, BOATS, ["teacher"], 2), SharedAgent(BC, BOATS, ["teacher"], 2)
    for agent, taught in ((marked, [True, False, False]), (plain, None)):
        agent.schedule.phase = Phase.TEACH
        agent.step(S0, [0.0, 0.0, 0.0], [STRAIGHT, STRAIGHT, STRAIGHT], taught=taught)
        agent.step(S1, [3.0, 0.0, 0.0], [TURN_LEFT, STRAIGHT, STRAIGHT], taught=taught)
    assert len(marked.learner_step.demos) == 1
    assert marked.checkpoint_bytes() == plain.checkpoint_bytes()


@pytest.mark.parametrize("taught, applied, match", [
    ([False, True], [STRAIGHT, STRAIGHT, STRAIGHT], r"expected taught \(3,\); got \(2,\)"),
    ([[False, True, False]], [STRAIGHT, STRAIGHT, STRAIGHT], r"expected taught \(3,\); got \(1, 3\)"),
    ([False, True, False], [STRAIGHT, 3, STRAIGHT], "boat robot1: applied action not in 0..2"),
    ([False, False, True], [STRAIGHT, STRAIGHT, -1], "boat robot2: applied action not in 0..2"),
])
def test_a_malformed_mask_or_a_taught_robots_bad_action_is_refused_and_changes_nothing(taught, applied, match):
    agent = anchored_agent()
    agent.step(S0, [0.0, 0.0, 0.0], [STRAIGHT, STRAIGHT, STRAIGHT])
    before = agent.checkpoint_bytes()
    with pytest.raises(InvalidInput, match=match):
        agent.step(S1, [0.0, 1.0, 1.0], applied, taught=taught)
    assert agent.step_count == 1 and len(agent.learner_step.demos) == 0
    assert agent.checkpoint_bytes() == before


def test_an_untaught_or_absent_robots_applied_action_is_not_read():
    agent = anchored_agent()
    agent.step(S0, [0.0, 0.0, 0.0], [STRAIGHT, STRAIGHT, STRAIGHT])
    agent.step(S1, [0.0, 1.0, 1.0], [STRAIGHT, 3, STRAIGHT], taught=[False, False, True])
    agent.step(S0, [0.0, 1.0, 1.0], [STRAIGHT, STRAIGHT, 9], present=[True, True, False],
               taught=[False, False, True])
    assert agent.step_count == 3 and len(agent.learner_step.demos) == 1


def schedule_run(config: AgentConfig, frames: int, mask: str) -> tuple[np.ndarray, SharedAgent]:
    """The toy world's loop (agent_toy.run) through the schedule, ``step`` called without a mask ("never"),
    with taught=None ("none") or with an all-False one ("empty"). Returns every frame's actions and the agent."""
    agent = SharedAgent(config, BOATS, ["teacher"], 72)
    world = RingWorld(3)
    history = []
    for _ in range(frames):
        inputs = (world.states(), world.reward, world.applied)
        if mask == "never":
            decision = agent.step(*inputs)
        else:
            decision = agent.step(*inputs, None, None if mask == "none" else np.zeros(3, dtype=bool))
        world.anchored = decision.anchored.copy()
        actions = decision.actions.copy()
        actions[agent.is_teacher] = world.teacher_action()
        history.append(actions)
        world.step(actions)
    return np.array(history), agent


@pytest.mark.parametrize("config", [BC, DQFD_TD], ids=["bc", "dqfd"])
def test_no_mask_or_an_empty_one_is_bit_identical_to_a_run_that_never_passes_it(config):
    never, reference = schedule_run(config, 400, "never")
    assert {c.phase for c in reference.schedule.history} >= {Phase.TEACH, Phase.ANCHOR}
    assert len(reference.learner_step.demos) > 0 and reference.network.updates > config.pretrain_updates
    for mask in ("none", "empty"):
        history, agent = schedule_run(config, 400, mask)
        np.testing.assert_array_equal(history, never, err_msg=mask)
        assert agent.checkpoint_bytes() == reference.checkpoint_bytes(), mask


def test_through_the_schedule_each_frame_adds_the_sailing_teachers_and_the_taught_robots_transitions():
    """bc through RECORD, TEACH and ANCHOR on the toy world, robot2 sailed by the teacher every third frame (as
    the trainer's loop does it: the action replaced, the mask passed with the next frame): each frame adds the
    teacher's transition while it sails (not in ANCHOR, where it is anchored) and robot2's when it was taught."""
    agent = SharedAgent(BC, BOATS, ["teacher"], 72)
    world = RingWorld(3)
    taught = np.zeros(3, dtype=bool)
    phases, kept_actions = set(), []
    for frame in range(400):
        old_phase, held = agent.phase, len(agent.learner_step.demos)
        decision = agent.step(world.states(), world.reward, world.applied, taught=taught)
        expected = int(frame > 0 and old_phase is not Phase.ANCHOR) + int(frame > 0 and bool(taught[2]))
        assert len(agent.learner_step.demos) - held == expected, (frame, old_phase)
        if taught[2]:
            kept_actions.append(decision.actions[2] == world.applied[2])
        phases.add(old_phase)
        world.anchored = decision.anchored.copy()
        actions = decision.actions.copy()
        actions[0] = world.teacher_action()
        taught = np.array([False, False, frame % 3 == 0])
        if taught[2]:
            actions[2] = (frame // 3) % 3
        world.step(actions)
    assert {Phase.RECORD, Phase.TEACH, Phase.ANCHOR} <= phases
    assert len(agent.learner_step.robots) == 0
    assert len(kept_actions) == 133 and all(kept_actions)  # a taught robot keeps the applied action


# --- the paper learner: the Q update -----------------------------------------------------------------------


def paper_agent(phase: Phase = Phase.ANCHOR) -> SharedAgent:
    """Teacher and one robot on a two-cell partition of a 1-d state (cell 0 about 0, cell 1 about 10), greedy,
    alpha = gamma = 0.5, Q(0) = (0, 0, 1) (the robot's greedy choice there: right), Q(1) = (2, -1, 0)."""
    config = in_paper_world(AgentConfig(m=2, alpha=0.5, gamma=0.5, epsilon=0.0, total_steps=100))
    q = np.array([[0.0, 0.0, 1.0], [2.0, -1.0, 0.0]])
    agent = SharedAgent(config, ["teacher", "robot"], ["teacher"], 1, discretiser=Discretiser([[0.0], [10.0]]),
                        q=q)
    agent.schedule.phase = phase
    return agent


def test_a_taught_robots_q_update_uses_the_applied_action():
    agent = paper_agent()
    assert agent.step([[0.0], [0.0]], [0.0, 0.0], [STRAIGHT, STRAIGHT]).actions[1] == TURN_RIGHT
    decision = agent.step([[0.0], [10.0]], [0.0, 6.0], [STRAIGHT, TURN_LEFT], taught=[False, True])
    # Q(0, left) = 0.5 * 0 + 0.5 * (6 + 0.5 * max Q(1)) = 0.5 * (6 + 1) = 3.5; Q(0, right) untouched
    np.testing.assert_array_equal(agent.q, [[3.5, 0.0, 1.0], [2.0, -1.0, 0.0]])
    assert decision.actions[1] == TURN_LEFT  # it keeps the teacher's action for the next frame
    # The next frame untaught: its transition is (cell 1, left), the action it kept, with its own update:
    # Q(1, left) = 0.5 * 2 + 0.5 * (-2 + 0.5 * max Q(0)) = 1 + 0.5 * (-2 + 1.75) = 0.875
    agent.step([[0.0], [0.0]], [0.0, -2.0], [STRAIGHT, TURN_LEFT])
    np.testing.assert_array_equal(agent.q, [[3.5, 0.0, 1.0], [0.875, -1.0, 0.0]])


def test_an_untaught_robots_q_update_uses_its_own_choice():
    agent = paper_agent()
    agent.step([[0.0], [0.0]], [0.0, 0.0], [STRAIGHT, STRAIGHT])
    agent.step([[0.0], [10.0]], [0.0, 6.0], [STRAIGHT, TURN_LEFT])
    # Q(0, right) = 0.5 * 1 + 0.5 * (6 + 0.5 * 2) = 4
    np.testing.assert_array_equal(agent.q, [[0.0, 0.0, 4.0], [2.0, -1.0, 0.0]])


def test_a_taught_robot_learns_nothing_where_robots_do_not_learn():
    """In RECORD the robots are anchored and nobody learns; in DONE Q is frozen: a mask changes neither."""
    for phase in (Phase.RECORD, Phase.DONE):
        agent = paper_agent(phase)
        agent.step([[0.0], [0.0]], [0.0, 0.0], [STRAIGHT, STRAIGHT], taught=[False, True])
        agent.step([[0.0], [10.0]], [0.0, 6.0], [STRAIGHT, TURN_LEFT], taught=[False, True])
        np.testing.assert_array_equal(agent.q, [[0.0, 0.0, 1.0], [2.0, -1.0, 0.0]])


def test_the_paper_learner_refuses_a_taught_robots_bad_action_and_changes_nothing():
    agent = paper_agent()
    agent.step([[0.0], [0.0]], [0.0, 0.0], [STRAIGHT, STRAIGHT])
    before = agent.checkpoint_bytes()
    with pytest.raises(InvalidInput, match="boat robot: applied action not in 0..2"):
        agent.step([[0.0], [10.0]], [0.0, 6.0], [STRAIGHT, 3], taught=[False, True])
    with pytest.raises(InvalidInput, match="expected taught"):
        agent.step([[0.0], [10.0]], [0.0, 6.0], [STRAIGHT, TURN_LEFT], taught=[True, False, True])
    assert agent.step_count == 1 and agent.checkpoint_bytes() == before
    np.testing.assert_array_equal(agent.q, [[0.0, 0.0, 1.0], [2.0, -1.0, 0.0]])


# --- the teacher's offers, taken in ANCHOR only ----------------------------------------------------------------


def test_in_anchor_every_robot_with_a_teachers_action_takes_it():
    actions = np.array([STRAIGHT, TURN_LEFT, TURN_RIGHT, TURN_LEFT, STRAIGHT])
    offers = np.array([NO_TEACHER, TURN_RIGHT, NO_TEACHER, STRAIGHT, TURN_LEFT])
    taught = np.array([True, False, True, False, False])  # the last frame's: cleared where no offer
    take_teacher_actions(Phase.ANCHOR, actions, offers, taught)
    assert actions.tolist() == [STRAIGHT, TURN_RIGHT, TURN_RIGHT, STRAIGHT, TURN_LEFT]
    assert taught.tolist() == [False, True, False, True, True]
    assert offers.tolist() == [NO_TEACHER, TURN_RIGHT, NO_TEACHER, STRAIGHT, TURN_LEFT]
    assert NO_TEACHER == -1


@pytest.mark.parametrize("phase", [Phase.RECORD, Phase.TEACH, Phase.DONE, Phase.EVALUATE])
def test_outside_anchor_no_offer_is_taken(phase):
    actions = np.array([STRAIGHT, TURN_LEFT, TURN_RIGHT])
    taught = np.array([True, True, True])
    take_teacher_actions(phase, actions, np.array([TURN_LEFT, TURN_RIGHT, STRAIGHT]), taught)
    assert actions.tolist() == [STRAIGHT, TURN_LEFT, TURN_RIGHT]
    assert taught.tolist() == [False, False, False]


def test_no_offer_in_anchor_takes_nobody():
    actions = np.array([TURN_LEFT, TURN_RIGHT, STRAIGHT])
    taught = np.array([False, True, True])
    take_teacher_actions(Phase.ANCHOR, actions, np.full(3, NO_TEACHER), taught)
    assert actions.tolist() == [TURN_LEFT, TURN_RIGHT, STRAIGHT] and not taught.any()


@pytest.mark.parametrize("phase, robot_demos", [(Phase.ANCHOR, 1), (Phase.TEACH, 0)])
def test_an_offer_taken_is_the_robots_demonstration_with_the_next_frame(phase, robot_demos):
    """As the trainer and agent_node run it: the decision, the offers taken into its actions, those actions
    applied and the mask passed with the next frame. In ANCHOR robot1's frame is a demonstration with the
    teacher's turn; in TEACH the offer is not taken, and the demonstrations are the sailing teacher's alone."""
    agent = SharedAgent(BC, BOATS, ["teacher"], 2)
    agent.schedule.phase = phase
    taught = np.zeros(3, dtype=bool)
    decision = agent.step(S0, [0.0, 0.0, 0.0], [STRAIGHT, STRAIGHT, STRAIGHT], taught=taught)
    actions = decision.actions.copy()
    take_teacher_actions(decision.phase, actions, np.array([NO_TEACHER, TURN_RIGHT, NO_TEACHER]), taught)
    assert taught.tolist() == [False, phase is Phase.ANCHOR, False]
    assert actions[1] == (TURN_RIGHT if phase is Phase.ANCHOR else STRAIGHT)
    agent.step(S1, [0.0, 6.0, 2.0], actions, taught=taught)
    demos = agent.learner_step.demos
    assert len(demos) == robot_demos + int(phase is Phase.TEACH)
    states, demo_actions, rewards, nexts = rows(demos)
    if phase is Phase.ANCHOR:
        np.testing.assert_array_equal(states, S0[1:2].astype(np.float32))
        assert demo_actions.tolist() == [TURN_RIGHT] and rewards.tolist() == [6.0 * BC.reward_scale]
        np.testing.assert_array_equal(nexts, S1[1:2].astype(np.float32))
    else:
        np.testing.assert_array_equal(states, S0[0:1].astype(np.float32))  # the teacher's own transition


# --- the takeover records, paired with the frames (FrameInputs) -------------------------------------------------


D = 4
W = math.radians(40.0)  # the turn rate of these tests' world
TIMEOUT_S = 0.5
MALFORMED = "in_control not 0 or 1, or a non-finite yaw rate"


def watched_inputs(takeover_boats=(1, 2)):
    faults = Counter()
    clock = ManualClock()
    inputs = FrameInputs(BOATS, D, W, clock, TIMEOUT_S, lambda topic, fault: faults.update([f"{topic}:{fault}"]),
                         takeover_boats=takeover_boats)
    return inputs, faults, clock


def boat_parts(inputs, k: int) -> list:
    """Every boat's state, reward and odom of frame ``k``: the frames they release."""
    released = []
    for b in range(len(BOATS)):
        released += inputs.state(b, stamp(k), np.full(D, 10.0 * k + b))
        released += inputs.reward(b, stamp(k), float(k + b))
        released += inputs.odom(b, stamp(k), 0.0)
    return released


@pytest.mark.parametrize("records, expected", [
    (((1.0, W), (0.0, 0.0)), [NO_TEACHER, TURN_LEFT, NO_TEACHER]),
    (((0.0, W), (1.0, -W)), [NO_TEACHER, NO_TEACHER, TURN_RIGHT]),
    (((1.0, 0.0), (1.0, 0.4 * W)), [NO_TEACHER, STRAIGHT, STRAIGHT]),
    (((0.0, -W), (0.0, W)), [NO_TEACHER, NO_TEACHER, NO_TEACHER]),
])
def test_a_frame_waits_for_its_takeover_records_and_holds_the_teachers_actions(records, expected):
    inputs, faults, _ = watched_inputs()
    assert inputs.takeover_boats == (1, 2)
    assert boat_parts(inputs, 3) == []  # every boat's own parts came: the takeover records are awaited
    assert inputs.takeover(1, stamp(3), *records[0]) == []
    (frame,) = inputs.takeover(2, stamp(3), *records[1])
    assert frame.stamp == stamp(3) and frame.present.tolist() == [True, True, True]
    assert frame.teacher_actions.dtype == np.int64 and frame.teacher_actions.tolist() == expected
    assert frame.applied.tolist() == [STRAIGHT] * 3  # the robots' own applied actions are the odom's
    assert not faults


def test_a_missing_takeover_record_leaves_its_robot_to_the_agent_and_is_counted():
    inputs, faults, clock = watched_inputs()
    boat_parts(inputs, 5)
    inputs.takeover(2, stamp(5), 1.0, -W)
    clock.now = TIMEOUT_S
    (frame,) = inputs.poll()
    assert frame.present.tolist() == [True, True, True]  # robot1's own parts all came
    assert frame.teacher_actions.tolist() == [NO_TEACHER, NO_TEACHER, TURN_RIGHT]
    assert faults == {"frame:went on without the takeover of robot1": 1}
    assert inputs.takeover(1, stamp(5), 1.0, W) == []  # it comes after all: late, paired with nothing
    assert faults == {"frame:went on without the takeover of robot1": 1, "robot1/takeover:late": 1}


def test_without_any_takeover_record_the_frame_names_both_robots():
    inputs, faults, clock = watched_inputs()
    boat_parts(inputs, 0)
    clock.now = TIMEOUT_S
    (frame,) = inputs.poll()
    assert frame.teacher_actions.tolist() == [NO_TEACHER] * 3
    assert faults == {"frame:went on without the takeover of robot1, robot2": 1}


@pytest.mark.parametrize("in_control, yaw_rate, fault, counted", [
    (0.5, W, None, MALFORMED),
    (1.0, math.nan, None, MALFORMED),
    (1.0, math.inf, None, MALFORMED),
    (0.0, math.nan, None, MALFORMED),
    (1.0, W, "2 values of float64, expected 2 of float32", "2 values of float64, expected 2 of float32"),
])
def test_a_malformed_takeover_record_completes_its_frame_and_leaves_the_robot_to_the_agent(
        in_control, yaw_rate, fault, counted):
    inputs, faults, _ = watched_inputs()
    boat_parts(inputs, 2)
    inputs.takeover(2, stamp(2), 1.0, W)
    (frame,) = inputs.takeover(1, stamp(2), in_control, yaw_rate, fault)  # complete at once: no timeout needed
    assert frame.present.tolist() == [True, True, True]
    assert frame.teacher_actions.tolist() == [NO_TEACHER, NO_TEACHER, TURN_LEFT]
    assert faults == {f"robot1/takeover:{counted}": 1, "frame:went on without the takeover of robot1": 1}


def test_a_duplicate_takeover_record_is_dropped_and_the_first_counts():
    inputs, faults, _ = watched_inputs()
    boat_parts(inputs, 4)
    inputs.takeover(1, stamp(4), 1.0, -W)
    assert inputs.takeover(1, stamp(4), 0.0, 0.0) == []
    (frame,) = inputs.takeover(2, stamp(4), 0.0, 0.0)
    assert frame.teacher_actions.tolist() == [NO_TEACHER, TURN_RIGHT, NO_TEACHER]
    assert faults == {"robot1/takeover:duplicate": 1}


def test_frames_follow_one_another_with_their_own_takeover_records():
    """Three frames, each robot's record in control every other frame: each frame has its own records."""
    inputs, faults, _ = watched_inputs(takeover_boats=[2, 1])
    released = []
    for k in range(3):
        released += boat_parts(inputs, k)
        released += inputs.takeover(2, stamp(k), float(k % 2 == 0), -W)
        released += inputs.takeover(1, stamp(k), float(k % 2 == 1), W)
    assert [f.stamp for f in released] == [stamp(k) for k in range(3)] and not faults
    assert [f.teacher_actions.tolist() for f in released] == [
        [NO_TEACHER, NO_TEACHER, TURN_RIGHT], [NO_TEACHER, TURN_LEFT, NO_TEACHER], [NO_TEACHER, NO_TEACHER, TURN_RIGHT]]
    np.testing.assert_array_equal(released[1].states[:, 0], [10.0, 11.0, 12.0])


@pytest.mark.parametrize("takeover_boats", [(), None])
def test_without_takeover_boats_nothing_waits_for_a_takeover_record(takeover_boats):
    faults = Counter()
    extra = {} if takeover_boats is None else {"takeover_boats": takeover_boats}
    inputs = FrameInputs(BOATS, D, W, ManualClock(), TIMEOUT_S,
                         lambda topic, fault: faults.update([f"{topic}:{fault}"]),
                         **extra)
    (frame,) = boat_parts(inputs, 1)
    assert frame.teacher_actions is None and frame.present.all() and not faults
    assert inputs.takeover_boats == ()
