"""Unit tests of the ROS-free core: actions, update, selection, entropy, partition, S*, agent frames."""

import math

from agent_toy import PAPER_WORLD, RingWorld, in_paper_world, mean_squared_distance, run
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
import numpy as np
import pytest
from sail_agent.core import (
    MAX_ENTROPY_BITS,
    STRAIGHT,
    TURN_LEFT,
    TURN_RIGHT,
    AgentConfig,
    Discretiser,
    InvalidInput,
    PartitionError,
    Phase,
    QLearner,
    SharedAgent,
    action_of_yaw_rate,
    entropy_bits,
    s_star_construction,
    select_action,
    softmax,
    update_q,
    yaw_rate_of_action,
)
from sail_agent.core.discretiser import cells_from_dots
from scipy.stats import chisquare

BOATS = ["teacher", "robot1", "robot2"]


# --- actions ------------------------------------------------------------------------------

def test_actions_are_plus_one_zero_minus_one_turn_step_per_frame():
    w = PAPER_WORLD.turn_rate_radps
    assert w == pytest.approx(math.radians(40.0))  # 1 deg per frame at 40 frames/s
    np.testing.assert_allclose(yaw_rate_of_action([TURN_LEFT, STRAIGHT, TURN_RIGHT], w), [w, 0.0, -w])
    np.testing.assert_allclose(yaw_rate_of_action([TURN_LEFT, TURN_RIGHT], 0.25), [0.25, -0.25])


@pytest.mark.parametrize("w", [math.radians(40.0), math.radians(20.0)])
def test_action_of_yaw_rate_takes_the_nearest_action(w):
    assert action_of_yaw_rate(w, w) == TURN_LEFT
    assert action_of_yaw_rate(-w, w) == TURN_RIGHT
    assert action_of_yaw_rate(0.3 * w, w) == STRAIGHT
    assert action_of_yaw_rate(0.7 * w, w) == TURN_LEFT
    assert action_of_yaw_rate(-5 * w, w) == TURN_RIGHT  # beyond the maximum: still the nearest of three
    np.testing.assert_array_equal(action_of_yaw_rate(yaw_rate_of_action([0, 1, 2], w), w), [0, 1, 2])
    with pytest.raises(ValueError):
        action_of_yaw_rate(float("nan"), w)


def test_a_turn_at_20_frames_per_second_is_not_read_as_straight():
    # Half the yaw rate of 40 frames/s: decoded with that world's turn rate it would be a tie, read straight.
    w20 = math.radians(20.0)
    assert action_of_yaw_rate(w20, w20) == TURN_LEFT
    assert action_of_yaw_rate(w20, math.radians(40.0)) == STRAIGHT


# --- Q-learning ---------------------------------------------------------------------------

def test_update_rule_on_a_hand_worked_example():
    learner = QLearner(m=2, alpha=0.5, gamma=0.9, epsilon=0.0, beta=0.1)
    learner.q[1] = [5.0, -2.0, 3.0]
    # Q(0, right) = (1 - 0.5) * 0 + 0.5 * (-1 + 0.9 * max(5, -2, 3)) = 1.75
    update_q(learner.q, 0, TURN_RIGHT, -1.0, 1, learner.alpha, learner.gamma)
    assert learner.q[0, TURN_RIGHT] == pytest.approx(1.75)
    # Two boats in the same frame update in order: the second sees the first's result.
    # Q(1, left) = 0.5 * 5 + 0.5 * (10 + 0.9 * 5) = 9.75, then Q(0, right) = 0.5 * 1.75 + 0.5 * (0 + 0.9 * 9.75)
    update_q(learner.q, 1, TURN_LEFT, 10.0, 1, learner.alpha, learner.gamma)
    update_q(learner.q, 0, TURN_RIGHT, 0.0, 1, learner.alpha, learner.gamma)
    assert learner.q[1, TURN_LEFT] == pytest.approx(9.75)
    assert learner.q[0, TURN_RIGHT] == pytest.approx(0.5 * 1.75 + 0.5 * 0.9 * 9.75)
    np.testing.assert_array_equal(learner.q[0, :2], [0.0, 0.0])


def selection_probabilities(q_rows: np.ndarray, epsilon: float, beta: float) -> np.ndarray:
    """The exact action probabilities of the mixture rule: (1 - eps) greedy (ties shared) + eps softmax."""
    q_rows = np.atleast_2d(np.asarray(q_rows, dtype=np.float64))
    greedy = (q_rows == q_rows.max(axis=1, keepdims=True)).astype(np.float64)
    greedy /= greedy.sum(axis=1, keepdims=True)
    return (1.0 - epsilon) * greedy + epsilon * softmax(q_rows, beta)


def _select(learner, cells, rng, greedy_only=False):
    """The mixture rule for each cell, two uniforms per selection (as SharedAgent draws them)."""
    uniforms = rng.random((len(cells), 2))
    return np.array([select_action(learner.q[c], u[0], u[1], learner.epsilon, learner.beta, greedy_only)
                     for c, u in zip(cells, uniforms, strict=True)])


def test_update_defaults_are_the_papers():
    config = AgentConfig()
    assert (config.alpha, config.gamma, config.beta) == (0.001, 0.999, 0.1)
    assert (config.teach_rounds, config.anchor_steps, config.total_steps) == (10, 500_000, 3_000_000)


@pytest.mark.parametrize("row", [[-10.0, -12.0, -30.0], [0.0, 0.0, -5.0], [0.0, 0.0, 0.0], [-711.9, -717.9, -720.0]])
def test_selection_frequencies_match_the_mixture_probabilities(row):
    epsilon, beta, n = 0.3, 0.1, 60_000
    learner = QLearner(m=1, alpha=0.0, gamma=0.0, epsilon=epsilon, beta=beta, q=np.array([row]))
    actions = _select(learner, np.zeros(n, dtype=np.int64), np.random.default_rng(12345))
    counts = np.bincount(actions, minlength=3)
    expected = selection_probabilities(np.array(row), epsilon, beta)[0] * n
    keep = expected > 0
    assert counts[~keep].sum() == 0
    assert chisquare(counts[keep], expected[keep]).pvalue > 1e-3


def test_selection_probabilities_are_exact_for_a_known_row():
    p = selection_probabilities(np.array([0.0, 0.0, -10.0]), epsilon=0.2, beta=0.1)[0]
    soft = np.exp([0.0, 0.0, -1.0]) / np.exp([0.0, 0.0, -1.0]).sum()
    np.testing.assert_allclose(p, 0.8 * np.array([0.5, 0.5, 0.0]) + 0.2 * soft)


def test_greedy_only_always_takes_the_best_action():
    learner = QLearner(m=2, alpha=0.0, gamma=0.0, epsilon=1.0, beta=0.1, q=np.array([[1.0, 2.0, 0.0], [0, 0, 3]]))
    actions = _select(learner, np.array([0, 1] * 500), np.random.default_rng(0), greedy_only=True)
    np.testing.assert_array_equal(actions, [1, 2] * 500)


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, (4, 3), elements=st.floats(-1e6, 1e6)), st.floats(0.0, 10.0))
def test_entropy_is_between_zero_and_log2_3(q, beta):
    h = entropy_bits(q, beta)
    assert np.all(np.isfinite(h))
    assert np.all(h >= -1e-12) and np.all(h <= MAX_ENTROPY_BITS + 1e-12)


def test_entropy_extremes():
    assert entropy_bits(np.zeros((1, 3)), 0.1)[0] == pytest.approx(math.log2(3))
    assert entropy_bits(np.array([[0.0, -1e4, -1e4]]), 0.1)[0] == pytest.approx(0.0, abs=1e-12)
    # The paper's state 39: beta * (Q - max) = (0, -0.6, -0.81), so P = (0.502, 0.275, 0.223), H = 1.4945 bits.
    p = np.exp([0.0, -0.6, -0.81]) / np.exp([0.0, -0.6, -0.81]).sum()
    assert entropy_bits(np.array([[-711.9, -717.9, -720.0]]), 0.1)[0] == pytest.approx(-(p * np.log2(p)).sum())
    assert entropy_bits(np.array([[-711.9, -717.9, -720.0]]), 0.1)[0] == pytest.approx(1.4945, abs=1e-4)


# --- partition ----------------------------------------------------------------------------

def _clustered_states(rng, n_clusters=25, per_cluster=80, d=72):
    centres = rng.normal(scale=3.0, size=(n_clusters, d))
    return (centres[:, None, :] + rng.normal(scale=0.3, size=(n_clusters, per_cluster, d))).reshape(-1, d)


@pytest.mark.parametrize("method", ["random", "kmeans"])
def test_each_generator_maps_to_itself(method):
    recorded = _clustered_states(np.random.default_rng(3))
    part = Discretiser.from_recorded(recorded, 100, method, np.random.default_rng(4))
    np.testing.assert_array_equal(part.nearest(part.generators), np.arange(100))


def test_nearest_matches_brute_force():
    rng = np.random.default_rng(5)
    part = Discretiser(rng.normal(size=(500, 72)))
    queries = rng.normal(size=(64, 72))
    brute = np.argmin(((queries[:, None, :] - part.generators[None]) ** 2).sum(-1), axis=1)
    np.testing.assert_array_equal(part.nearest(queries), brute)


def test_cells_from_dots_is_the_first_least_value_in_order():
    """The four interleaved searches give the cell of one pass over the generators in order: the first least
    ||g||^2 - 2 x.g, ties to the lowest index, NaN never chosen, 0 when nothing is below +inf."""
    rng = np.random.default_rng(9)
    for trial in range(1_500):
        m = int(rng.integers(1, 23))
        dots = rng.integers(-2, 3, size=(3, m)) * 0.5  # coarse values: many ties
        norms = rng.integers(-2, 3, size=m) * 1.0
        for value, share in ((np.nan, 0.2), (np.inf, 0.2), (-np.inf, 0.1), (-0.0, 0.3)):
            if trial % 4 == 0:
                dots[rng.random(dots.shape) < share] = value
        expected = []
        for row in norms - 2.0 * dots:
            best, index = math.inf, 0
            for j, v in enumerate(row):
                if v < best:
                    best, index = v, j
            expected.append(index)
        assert cells_from_dots(dots, norms, np.empty(3, dtype=np.int64)).tolist() == expected, (dots, norms)


def test_kmeans_has_lower_within_cell_distance_than_random_picks():
    recorded = _clustered_states(np.random.default_rng(6))
    spread = {m: mean_squared_distance(Discretiser.from_recorded(recorded, 25, m, np.random.default_rng(7)), recorded)
              for m in ("random", "kmeans")}
    assert spread["kmeans"] < spread["random"]


def test_random_partition_picks_distinct_recorded_states():
    rng = np.random.default_rng(8)
    distinct = rng.normal(size=(30, 4))
    recorded = np.repeat(distinct, 5, axis=0)  # a stalled boat repeats its state
    part = Discretiser.from_recorded(recorded, 30, "random", rng)
    assert len(np.unique(part.generators, axis=0)) == 30
    with pytest.raises(PartitionError, match="only 30 distinct recorded states for m = 31"):
        Discretiser.from_recorded(recorded, 31, "random", rng)


def test_s_star_construction_on_a_hand_built_example():
    small = np.array([[0.0, 0.0], [10.0, 0.0]])
    small_q = np.array([[0.0, 0.0, 0.0], [0.0, -100.0, -100.0]])  # state 1 is decided: minimal entropy
    large = np.array([[1.0, 0.0], [9.0, 1.0], [11.0, -1.0], [-2.0, 0.0], [6.0, 0.0]])
    large_q = np.zeros((5, 3))
    result = s_star_construction(small, small_q, large, large_q, beta=0.1)
    assert result.s_star == 1
    np.testing.assert_array_equal(result.members, [1, 2, 4])
    np.testing.assert_allclose(result.member_entropy_bits, math.log2(3))
    assert result.s_star_entropy_bits < 0.01


# --- SharedAgent frames -------------------------------------------------------------------

SMALL = in_paper_world(AgentConfig(m=20, teach_rounds=2, anchor_steps=150, total_steps=900, measure_every_steps=100,
                                   seed=11))


def test_schedule_phase_sequence_on_the_toy_world():
    agent = SharedAgent(SMALL, BOATS, ["teacher"], 72)
    changes = []
    run(agent, RingWorld(3), 1000, changes)
    phases = [c.phase for c in changes]
    assert phases[:4] == [Phase.TEACH, Phase.ANCHOR, Phase.TEACH, Phase.ANCHOR]
    assert phases[-1] is Phase.DONE and changes[-1].step == SMALL.total_steps
    anchors = [c for c in changes if c.previous is Phase.ANCHOR and c.phase is Phase.TEACH]
    starts = {c.step for c in changes if c.phase is Phase.ANCHOR}
    assert anchors and all(c.step - SMALL.anchor_steps in starts for c in anchors)


def test_record_phase_anchors_robots_and_does_not_learn():
    agent = SharedAgent(SMALL, BOATS, ["teacher"], 72)
    world = RingWorld(3)
    decision = agent.step(world.states(), world.reward, world.applied)
    assert decision.phase is Phase.RECORD
    np.testing.assert_array_equal(decision.anchored, [False, True, True])
    np.testing.assert_array_equal(decision.actions[1:], [STRAIGHT, STRAIGHT])
    changes = []
    while not changes:
        run(agent, world, 1, changes)
    assert changes[0].phase is Phase.TEACH
    assert np.all(agent.q == 0.0)  # no update before the partition exists
    assert agent.discretiser is not None and agent.recorded_states.shape == (0, 72)
    assert not agent.anchored.any()


def test_teacher_transitions_use_the_applied_action():
    config = in_paper_world(AgentConfig(m=2, alpha=0.5, gamma=0.5, epsilon=0.0, total_steps=100))
    part = Discretiser(np.array([[0.0, 0.0], [10.0, 0.0]]))
    agent = SharedAgent(config, ["teacher", "robot"], ["teacher"], 2, discretiser=part)
    agent.schedule.phase = Phase.TEACH
    s0 = np.array([[0.0, 0.1], [10.0, 0.0]])
    agent.step(s0, [0.0, 0.0], [TURN_RIGHT, STRAIGHT])
    robot_action = agent.actions[1]
    agent.step(np.array([[10.0, 0.1], [0.0, 0.0]]), [-4.0, 6.0], [TURN_LEFT, STRAIGHT])
    # Teacher: cell 0 -> cell 1 with the action applied during that frame (left), reward -4.
    assert agent.q[0, TURN_LEFT] == pytest.approx(-2.0)
    # Robot: cell 1 -> cell 0 with its own chosen action, reward 6 (after the teacher's update).
    assert agent.q[1, robot_action] == pytest.approx(0.5 * 6.0 + 0.5 * 0.5 * agent.q[0].max())
    assert np.count_nonzero(agent.q) == 2


def test_absent_boat_is_not_updated_and_keeps_its_action():
    config = in_paper_world(AgentConfig(m=2, alpha=0.5, gamma=0.5, epsilon=0.0, total_steps=100))
    part = Discretiser(np.array([[0.0], [10.0]]))
    agent = SharedAgent(config, ["teacher", "robot"], ["teacher"], 1, discretiser=part)
    agent.schedule.phase = Phase.ANCHOR
    agent.step([[0.0], [10.0]], [0.0, 0.0], [STRAIGHT, STRAIGHT])
    kept = agent.actions[1]
    d = agent.step([[0.0], [np.nan]], [0.0, np.nan], [STRAIGHT, STRAIGHT], present=[True, False])
    assert d.actions[1] == kept and np.all(agent.q == 0.0)
    # No update spans the missing frame: the next frame only starts a new transition.
    agent.step([[0.0], [0.0]], [0.0, 5.0], [STRAIGHT, STRAIGHT])
    assert np.all(agent.q == 0.0)
    agent.step([[0.0], [0.0]], [0.0, 5.0], [STRAIGHT, STRAIGHT])
    assert agent.q[0].max() > 0.0


@pytest.mark.parametrize("bad, match", [
    ({"states": np.full((3, 72), np.inf)}, "boat teacher: non-finite state"),
    ({"rewards": [0.0, np.nan, 0.0]}, "boat robot1: non-finite reward"),
    ({"applied": [7, 1, 1]}, "applied action not in 0..2"),
    ({"states": np.zeros((3, 71))}, "expected states"),
])
def test_malformed_input_is_refused_and_changes_nothing(bad, match):
    agent = SharedAgent(SMALL, BOATS, ["teacher"], 72)
    args = {"states": np.zeros((3, 72)), "rewards": [1000.0, 0.0, 0.0], "applied": [1, 1, 1], **bad}
    with pytest.raises(InvalidInput, match=match):
        agent.step(args["states"], args["rewards"], args["applied"])
    assert agent.step_count == 0 and agent.targets.sum() == 0


def test_summed_reward_per_window():
    config = in_paper_world(AgentConfig(m=5, measure_every_steps=4, total_steps=100))
    agent = SharedAgent(config, BOATS, ["teacher"], 3)
    rng = np.random.default_rng(0)
    rewards = rng.integers(-5, 5, size=(12, 3)).astype(float)
    for r in rewards:
        agent.step(rng.normal(size=(3, 3)), r, [1, 1, 1])
    rows = agent.measurements.summed_reward
    np.testing.assert_array_equal(rows[:, 0], [4, 8, 12])
    np.testing.assert_allclose(rows[:, 1], rewards.reshape(3, 4, 3).sum(axis=(1, 2)))
    assert agent.measurements.entropy_bits is None


def test_same_seed_same_run_and_evaluate_is_greedy_without_updates():
    agents = [SharedAgent(SMALL, BOATS, ["teacher"], 72) for _ in range(2)]
    for agent in agents:
        run(agent, RingWorld(3), 600)
    np.testing.assert_array_equal(agents[0].q, agents[1].q)
    assert np.count_nonzero(agents[0].q) > 0
    evaluate = SharedAgent(AgentConfig(**{**SMALL.as_dict(), "evaluate": True}), BOATS, ["teacher"], 72,
                           discretiser=agents[0].discretiser, q=agents[0].q)
    world = RingWorld(3, seed=99)
    for _ in range(50):
        x = world.states()
        d = evaluate.step(x, world.reward, world.applied)
        assert d.phase is Phase.EVALUATE and not d.anchored.any()
        cells = evaluate.discretiser.nearest(x)
        np.testing.assert_array_equal(d.actions[1:], np.argmax(evaluate.q[cells[1:]], axis=1))
        world.step(d.actions)
    np.testing.assert_array_equal(evaluate.q, agents[0].q)


def test_config_refuses_out_of_range_values():
    with pytest.raises(ValueError, match="alpha = 1.5 must be in"):
        AgentConfig(alpha=1.5)
    with pytest.raises(ValueError, match="discretiser"):
        AgentConfig(discretiser="grid")
    with pytest.raises(ValueError, match="evaluate=True needs a partition"):
        SharedAgent(in_paper_world(AgentConfig(evaluate=True)), BOATS, ["teacher"], 72)


def test_forget_pending_makes_no_q_update_across_a_break():
    config = in_paper_world(AgentConfig(m=20, teach_rounds=2, anchor_steps=150, total_steps=900, seed=3))
    agent = SharedAgent(config, ["teacher", "robot1", "robot2"], ["teacher"], 72)
    world = RingWorld(3)
    while agent.phase is not Phase.TEACH:
        run(agent, world, 1)
    run(agent, world, 5)
    q = agent.q.copy()
    agent.forget_pending()
    run(agent, world, 1)
    np.testing.assert_array_equal(agent.q, q)
    run(agent, world, 1)
    assert not np.array_equal(agent.q, q)


@pytest.mark.parametrize("learner", ["paper", "dqfd"])
def test_compile_kernels_runs_a_scratch_agent_through_recording_into_learning(learner):
    from sail_agent.core.warm import compile_kernels

    config = in_paper_world(AgentConfig(learner=learner, m=100))
    scratch = compile_kernels(config, ["teacher", "robot1", "robot2"], ["teacher"], 72)
    assert scratch.phase is not Phase.RECORD and scratch.step_count > 10
    if learner == "dqfd":
        assert scratch.network.updates > scratch.config.pretrain_updates  # pre-trained, then trained on
    else:
        assert scratch.discretiser is not None and np.any(scratch.q != 0.0)  # a partition, and Q updated


def test_compile_kernels_for_an_evaluating_agent_without_teachers():
    from sail_agent.core.warm import compile_kernels

    config = in_paper_world(AgentConfig(m=100, evaluate=True))
    scratch = compile_kernels(config, ["robot1"], [], 72)  # a real boat's agent: its one boat, no teacher
    assert scratch.phase is not Phase.RECORD and scratch.discretiser is not None
