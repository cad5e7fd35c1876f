"""The schedule driven by the real sail_sim and sail_perception cores, in the headless loop of ARCHITECTURE.md.

obs = world.observe(); x = perception.state(...); decision = agent.step(x, rewards, applied);
world.set_anchored(...) for changes; world.step(yaw rates). The teacher is sail_teleop's
scripted tacking teacher (the one the demo and the headless experiment use).
"""

from agent_toy import mean_squared_distance
import numpy as np
import pytest
from sail_agent.core import AgentConfig, Discretiser, Phase, SharedAgent, action_of_yaw_rate, yaw_rate_of_action
from sail_perception.core import NearnessFourier, PerceptionConfig
from sail_sim.core import World, WorldConfig, default_course, describe
from sail_teleop.core import Autopilot

BOATS = ("teacher", "robot1", "robot2")
WORLD = WorldConfig()
CONFIG = AgentConfig(m=50, teach_rounds=1, anchor_steps=1000, total_steps=6500, measure_every_steps=500,
                     epsilon=0.1, seed=5).in_world(describe(WORLD, default_course(), BOATS))


def headless(config: AgentConfig, frames: int, swap_at: int | None = None, swap=None):
    """Run the loop; at frame ``swap_at`` replace the agent by ``swap(agent)`` (checkpoint round trip)."""
    world = World(WORLD, boat_names=BOATS)
    perception = NearnessFourier(PerceptionConfig())
    agent = SharedAgent(config, BOATS, ["teacher"], perception.state_size)
    teacher = Autopilot(world.course, world.config)
    turn_rate = config.turn_rate_radps
    rewards = np.zeros(len(BOATS))
    log = {"pose": [], "phase": [], "changes": [], "teacher_states": [], "anchored": []}
    anchored = np.zeros(len(BOATS), dtype=bool)
    for frame in range(frames):
        if frame == swap_at:
            agent = swap(agent)
        obs = world.observe()
        x = perception.state(obs.target_ranges, obs.boundary_ranges, obs.apparent_wind_body)
        applied = action_of_yaw_rate(obs.applied_yaw_rate_radps, turn_rate)
        decision = agent.step(x, rewards, applied)
        for b in np.flatnonzero(decision.anchored != anchored):
            world.set_anchored(int(b), bool(decision.anchored[b]))
        anchored = decision.anchored.copy()
        actions = decision.actions.copy()
        actions[0] = teacher.act(obs, 0)
        if decision.phase is Phase.RECORD:
            log["teacher_states"].append(x[0].copy())
        if decision.phase_change is not None:
            log["changes"].append(decision.phase_change)
        log["pose"].append(obs.pose.copy())
        log["phase"].append(decision.phase)
        log["anchored"].append(world.anchored)
        rewards = world.step(yaw_rate_of_action(actions, turn_rate)).reward
    return agent, world, {k: (np.array(v) if k in ("pose", "anchored") else v) for k, v in log.items()}


@pytest.fixture(scope="module")
def run():
    return headless(CONFIG, 6600)


def test_phase_sequence_on_the_real_sim(run):
    agent, world, log = run
    changes = log["changes"]
    sequence = [c.phase for c in changes]
    alternating = [Phase.TEACH if k % 2 == 0 else Phase.ANCHOR for k in range(len(sequence) - 1)]
    assert sequence == alternating + [Phase.DONE]
    assert sequence.count(Phase.ANCHOR) >= 2
    assert changes[-1].step == CONFIG.total_steps
    for previous, change in zip(changes, changes[1:], strict=False):
        if change.previous is Phase.ANCHOR and change.phase is Phase.TEACH:
            assert change.step - previous.step == CONFIG.anchor_steps
    # The first round took the teacher about as long as the paper's human (1,424.8 steps).
    assert 800 < changes[0].step < 2500


def test_roles_of_each_phase_on_the_real_sim(run):
    agent, world, log = run
    pose, phase, anchored = log["pose"], np.array([p.value for p in log["phase"]]), log["anchored"]
    record = np.flatnonzero(phase == "record")
    anchor = np.flatnonzero(phase == "anchor")
    # Robots hold their start during RECORD; the teacher sails.
    assert np.all(anchored[record][:, 1:]) and not anchored[record][:, 0].any()
    np.testing.assert_array_equal(pose[record[-1] + 1, 1:], pose[0, 1:])
    assert np.linalg.norm(pose[record[-1], 0, :2] - pose[0, 0, :2]) > 10.0
    # Released robots move; the anchored teacher holds still during ANCHOR.
    assert np.linalg.norm(pose[-1, 1:, :2] - pose[0, 1:, :2], axis=1).min() > 5.0
    segments = np.split(anchor, np.flatnonzero(np.diff(anchor) > 1) + 1)
    assert len(segments) >= 2
    for segment in segments:
        # Anchoring applies from the phase's first frame on, so the pose holds from the next frame.
        np.testing.assert_array_equal(pose[segment[1:], 0], np.broadcast_to(pose[segment[1], 0], (len(segment) - 1, 3)))
        assert np.all(anchored[segment][:, 0]) and not anchored[segment][:, 1:].any()
    # Q learned from every boat: it changed, and in more states than the teacher alone would visit.
    assert np.count_nonzero(agent.q) > 0
    visited = np.count_nonzero(np.any(agent.q != 0.0, axis=1))
    assert visited >= 5
    rows = agent.measurements.summed_reward
    np.testing.assert_array_equal(rows[:, 0], np.arange(1, 6600 // 500 + 1) * 500)


def test_kmeans_beats_random_picks_on_recorded_teacher_states(run):
    _, _, log = run
    recorded = np.unique(np.array(log["teacher_states"]), axis=0)
    assert recorded.shape[0] > 500
    spread = {method: mean_squared_distance(Discretiser.from_recorded(recorded, 50, method, np.random.default_rng(1)),
                                            recorded) for method in ("random", "kmeans")}
    assert spread["kmeans"] < spread["random"]


def test_resume_from_a_checkpoint_on_the_real_sim_is_exact(run, tmp_path):
    reference, _, _ = run

    def round_trip(agent):
        agent.save(tmp_path / "agent.npz")
        return SharedAgent.load(tmp_path / "agent.npz", CONFIG, BOATS, ["teacher"], agent.state_size)

    resumed, _, log = headless(CONFIG, 6600, swap_at=3000, swap=round_trip)
    np.testing.assert_array_equal(resumed.q, reference.q)
    np.testing.assert_array_equal(resumed.measurements.summed_reward, reference.measurements.summed_reward)
    assert resumed.schedule.history == reference.schedule.history
