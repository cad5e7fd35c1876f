"""The dqfd learner: its loss on hand-worked examples, its gradients against finite differences, Adam's first
step, the replay ring, exact resume from a checkpoint, and the roles it keeps."""

from agent_toy import RingWorld, in_paper_world, run
import numpy as np
import pytest
from sail_agent.core import AgentConfig, CheckpointMismatch, Phase, SharedAgent
from sail_agent.core.network import Batch, LossWeights, QNetwork, adam, choose_action, dqfd_gradients, output_gradient
from sail_agent.core.replay import Replay

BOATS = ["teacher", "robot1", "robot2"]
DQFD = in_paper_world(AgentConfig(m=20, teach_rounds=2, anchor_steps=150, total_steps=900, measure_every_steps=50,
                                  seed=3, learner="dqfd", pretrain_updates=20, train_every_steps=4, batch_size=8,
                                  target_update_updates=5, hidden_units=8))
N = 800


def batch(q_actions, rewards=(0.0,), demo=(True,)):
    n = len(q_actions)
    return Batch(np.zeros((n, 2)), np.array(q_actions), np.array(rewards, dtype=float), np.zeros((n, 2)),
                 np.array(demo))


def test_large_margin_gradient_by_hand():
    """q = (1, 2, 0), teacher's action 0, margin 0.8: max_a q(a) + l(0, a) = max(1, 2.8, 0.8) at a = 1, so
    J_E = 2.8 - 1 = 1.8 and dJ/dq = (-1, +1, 0)."""
    q = np.array([[1.0, 2.0, 0.0]])
    g = output_gradient(q, np.zeros_like(q), batch([0]), LossWeights(0.0, 1.0, 0.8, 0.99, False))
    np.testing.assert_array_equal(g, [[-1.0, 1.0, 0.0]])


def test_large_margin_is_zero_once_the_teachers_action_leads_by_the_margin():
    q = np.array([[2.0, 1.1, 0.0]])  # 2.0 >= 1.1 + 0.8
    g = output_gradient(q, np.zeros_like(q), batch([0]), LossWeights(0.0, 1.0, 0.8, 0.99, False))
    np.testing.assert_array_equal(g, [[0.0, 0.0, 0.0]])


def test_td_gradient_by_hand():
    """q(s, 2) = 0.5, r = -0.001, gamma = 0.9, max_a Q'(s', a) = 1.0: y = 0.899, dJ/dq(s, 2) = 0.5 - 0.899."""
    q = np.array([[0.0, 0.0, 0.5]])
    next_q = np.array([[1.0, -3.0, 0.2]])
    g = output_gradient(q, next_q, batch([2], rewards=[-0.001], demo=[False]), LossWeights(1.0, 1.0, 0.8, 0.9, False))
    np.testing.assert_allclose(g, [[0.0, 0.0, 0.5 - 0.899]], rtol=0, atol=1e-15)


def test_cross_entropy_gradient_is_softmax_minus_the_teachers_one_hot():
    q = np.array([[0.0, np.log(2.0), np.log(3.0)]])  # softmax = (1, 2, 3) / 6
    g = output_gradient(q, np.zeros_like(q), batch([1]), LossWeights(0.0, 2.0, 0.8, 0.9, True))
    np.testing.assert_allclose(g, 2.0 * (np.array([[1, 2, 3]]) / 6.0 - [[0, 1, 0]]), rtol=1e-12)


def _loss(net, target, b, w):
    q = net.q(b.states)
    n = len(b.actions)
    rows = np.arange(n)
    y = b.rewards + w.gamma * target.q(b.next_states).max(axis=1)
    td = 0.5 * w.td_weight * np.sum((q[rows, b.actions] - y) ** 2) / n
    d = np.flatnonzero(b.demo)
    margins = q[d] + w.margin
    margins[np.arange(len(d)), b.actions[d]] -= w.margin
    return td + w.margin_weight * np.sum(margins.max(axis=1) - q[d, b.actions[d]]) / n


def test_gradients_match_finite_differences():
    rng = np.random.default_rng(5)
    net, target = QNetwork(4, 6, 3, rng), QNetwork(4, 6, 3, rng)
    net.set_standardisation(rng.normal(size=(50, 4)))
    b = Batch(rng.normal(size=(7, 4)), rng.integers(0, 3, 7), rng.normal(size=7) * 0.1, rng.normal(size=(7, 4)),
              np.array([True, False, True, True, False, True, False]))
    w = LossWeights(0.7, 1.3, 0.8, 0.95, False)
    grads = dqfd_gradients(net, target, b, w)
    for name in ("w1", "b1", "w2", "b2"):
        p = net.params[name]
        numeric = np.zeros_like(p)
        for i in np.ndindex(p.shape):
            old = p[i]
            p[i] = old + 1e-6
            up = _loss(net, target, b, w)
            p[i] = old - 1e-6
            down = _loss(net, target, b, w)
            p[i] = old
            numeric[i] = (up - down) / 2e-6
        np.testing.assert_allclose(grads[name], numeric, rtol=1e-4, atol=1e-7, err_msg=name)


def test_adams_first_step_moves_each_weight_by_the_learning_rate_against_its_gradient():
    net = QNetwork(2, 3, 3, np.random.default_rng(0))
    before = {k: v.copy() for k, v in net.params.items()}
    for k, v in net.params.items():
        g = np.where(np.arange(v.size) % 2 == 0, 2.0, -0.5)
        m, second = net.moments[k]
        adam(v.reshape(-1), g, m.reshape(-1), second.reshape(-1), 0.01, 1)
        np.testing.assert_allclose((v - before[k]).reshape(-1), -0.01 * np.sign(g), rtol=1e-6)


def test_replay_keeps_the_newest_capacity_transitions():
    replay = Replay(3, 2)
    for k in range(5):
        replay.add_one(np.full(2, k), k % 3, float(k), np.full(2, k + 1))
    assert len(replay) == 3 and replay.added == 5
    out = (np.zeros((200, 2)), np.zeros(200, dtype=np.int64), np.zeros(200), np.zeros((200, 2)))
    replay.sample_into(np.random.default_rng(0), out, 0, 200)
    states, actions, rewards, next_states = out
    assert set(rewards.tolist()) == {2.0, 3.0, 4.0}
    np.testing.assert_array_equal(states[:, 0], rewards)
    np.testing.assert_array_equal(next_states[:, 0], rewards + 1)
    np.testing.assert_array_equal(actions, rewards % 3)


def test_replay_samples_without_next_states_leave_them_untouched():
    replay = Replay(10, 2)
    for k in range(4):
        replay.add_one(np.full(2, k), 0, float(k), np.full(2, 10 + k))
    out = (np.zeros((50, 2)), np.zeros(50, dtype=np.int64), np.zeros(50), np.full((50, 2), -1.0))
    replay.sample_into(np.random.default_rng(1), out, 0, 50, next_states=False)
    assert set(out[2].tolist()) == {0.0, 1.0, 2.0, 3.0}  # every held transition, none beyond
    assert (out[3] == -1.0).all()


def test_a_robots_greedy_choice_is_the_argmax_of_the_batch_forward():
    rng = np.random.default_rng(7)
    net = QNetwork(5, 9, 3, rng)
    net.set_standardisation(rng.normal(size=(30, 5)))
    states = rng.normal(size=(200, 5))
    greedy = np.array([0.0, 1.0, 1.0])  # epsilon 0, beta 1, greedy only
    chosen = [choose_action(s, net.layers, 0.5, 0.0, greedy) for s in states]
    np.testing.assert_array_equal(chosen, net.q(states).argmax(axis=1))


def _uninterrupted(config=DQFD):
    agent = SharedAgent(config, BOATS, ["teacher"], 72)
    run(agent, RingWorld(3), N)
    return agent


@pytest.mark.parametrize("variant", [{}, {"td_weight": 0.0, "demo_loss": "cross_entropy"},
                                     {"td_weight": 0.0, "demo_loss": "cross_entropy", "reaction_steps": 7}])
def test_resume_at_any_phase_gives_the_same_run(tmp_path, variant):
    config = AgentConfig(**{**DQFD.as_dict(), **variant})
    reference = _uninterrupted(config)
    phases = set()
    for k in (40, 250, 460, 610):
        world = RingWorld(3)
        first = SharedAgent(config, BOATS, ["teacher"], 72)
        run(first, world, k)
        phases.add(first.phase)
        first.save(tmp_path / f"run_{k}.npz")
        resumed = SharedAgent.load(tmp_path / f"run_{k}.npz", config, BOATS, ["teacher"], 72)
        del first
        run(resumed, world, N - k)
        for name, value in reference.network.params.items():
            np.testing.assert_array_equal(resumed.network.params[name], value, err_msg=f"{name} after resume at {k}")
        np.testing.assert_array_equal(resumed.actions, reference.actions)
        assert resumed.schedule.history == reference.schedule.history
        assert resumed.rng.bit_generator.state == reference.rng.bit_generator.state
        assert resumed.learner_step.rng.bit_generator.state == reference.learner_step.rng.bit_generator.state
    assert {Phase.RECORD, Phase.TEACH, Phase.ANCHOR} <= phases
    assert reference.network.updates > DQFD.pretrain_updates  # it trained beyond the pre-training


def test_only_the_teacher_demonstrates_and_robots_transitions_only_feed_the_td_loss():
    with_td = _uninterrupted()
    assert len(with_td.learner_step.demos) > 0 and len(with_td.learner_step.robots) > 0
    without = _uninterrupted(AgentConfig(**{**DQFD.as_dict(), "td_weight": 0.0}))
    assert len(without.learner_step.demos) == len(with_td.learner_step.demos)
    assert len(without.learner_step.robots) == 0


def test_a_dqfd_config_is_checked():
    with pytest.raises(ValueError, match="learner = 'deep'"):
        AgentConfig(learner="deep")
    with pytest.raises(ValueError, match="demo_loss"):
        AgentConfig(demo_loss="hinge")
    with pytest.raises(ValueError, match="batch_size = 0"):
        AgentConfig(batch_size=0)


def test_forget_pending_makes_no_transition_across_a_break():
    agent = SharedAgent(DQFD, BOATS, ["teacher"], 72)
    world = RingWorld(3)
    while agent.phase is not Phase.TEACH:
        run(agent, world, 1)
    run(agent, world, 5)
    held = len(agent.learner_step.demos)
    agent.forget_pending()
    assert not agent.has_prev.any()
    run(agent, world, 1)  # the first frame after the break: no transition ends in it
    assert len(agent.learner_step.demos) == held
    run(agent, world, 1)
    assert len(agent.learner_step.demos) == held + 1


def test_evaluate_may_act_for_other_boats_with_the_shared_network(tmp_path):
    reference = _uninterrupted()
    reference.save(tmp_path / "agent.npz")
    evaluate = AgentConfig(**{**DQFD.as_dict(), "evaluate": True})
    agent = SharedAgent.load(tmp_path / "agent.npz", evaluate, ["boat7", "boat8"], [], 72)
    assert agent.boat_names == ("boat7", "boat8") and agent.phase is Phase.EVALUATE
    for name, value in reference.network.params.items():
        np.testing.assert_array_equal(agent.network.params[name], value)
    assert not agent.has_prev.any() and agent.targets.tolist() == [0, 0]  # fresh per-boat memory
    states = np.random.default_rng(0).normal(size=(20, 2, 72))
    for frame in states:
        q = np.sort(reference.network.q(frame), axis=1)
        decision = agent.step(frame, np.zeros(2), np.zeros(2, dtype=np.int64))
        unique = q[:, -1] > q[:, -2]
        np.testing.assert_array_equal(decision.actions[unique], reference.network.q(frame).argmax(axis=1)[unique])
    with pytest.raises(CheckpointMismatch, match="other boats only to evaluate"):
        SharedAgent.load(tmp_path / "agent.npz", DQFD, ["boat7", "boat8"], [], 72)


def test_a_teachers_reaction_time_labels_each_demonstration_with_the_action_applied_that_many_frames_later():
    """reaction_steps d = 3: the teacher's demonstration of frame t (its state s_t) carries the action applied
    at t + 3; the newest three keep their own until then, and a break in its demonstrations (anchored, absent)
    starts the count anew, so no label crosses it."""
    config = AgentConfig(**{**DQFD.as_dict(), "reaction_steps": 3, "pretrain_updates": 0})
    agent = SharedAgent(config, BOATS, ["teacher"], 4)
    applied = [1, 0, 2, 2, 0, 1, 0, 2, 1, 1]
    rewards = np.full(3, -1.0)
    for k, a in enumerate(applied):
        present = None if k != 6 else np.array([False, True, True])  # the teacher absent at frame 6
        agent.step(np.full((3, 4), float(k)), rewards, np.array([a, 1, 1]), present)
    demos = agent.learner_step.demos
    states, actions = demos._states[:len(demos), 0], demos._actions[:len(demos)]
    # Transition k-1 -> k is stored at frame k with the action applied during frame k-1 (``applied[k]``); the
    # absent frame 6 breaks the pending transition: frames 1-5 stored, then 8-9 (7 only starts anew).
    assert states.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0, 7.0, 8.0]
    own = [applied[k] for k in (1, 2, 3, 4, 5, 8, 9)]
    assert actions.tolist() == [own[3], own[4], own[2], own[3], own[4], own[5], own[6]]
    assert agent.learner_step.demo_streak[0] == 2


def test_a_checkpoint_from_before_the_reaction_time_loads_as_a_teacher_of_none(tmp_path):
    from sail_agent.core.checkpoint import encode_checkpoint, read_checkpoint

    agent = _uninterrupted()
    agent.save(tmp_path / "new.npz")
    header, arrays = read_checkpoint(tmp_path / "new.npz")
    del header["config"]["reaction_steps"], header["config"]["takeover"], arrays["demo_rows"], arrays["demo_streak"]
    (tmp_path / "old.npz").write_bytes(encode_checkpoint(header, arrays))
    old = SharedAgent.load(tmp_path / "old.npz")
    assert old.config == agent.config and old.config.reaction_steps == 0
    assert old.learner_step.demo_streak.tolist() == [0, 0, 0]
