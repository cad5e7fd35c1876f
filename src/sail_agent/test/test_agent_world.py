"""The world's values in the agent: turn rate, target reward and targets per round come from the world."""

import math

from agent_toy import PAPER_WORLD
import numpy as np
import pytest
from sail_agent.core import AgentConfig, CheckpointMismatch, Checkpoints, Phase, SharedAgent
from sail_common.world import WorldMismatch
from sail_sim.core import Course, WorldConfig, default_course, describe

BOATS = ("teacher", "robot1", "robot2")


def three_target_course() -> Course:
    base = default_course()
    south = [(-10.0, -30.0), (10.0, -30.0), (10.0, -20.0), (-10.0, -20.0)]
    return Course(boundary=base.boundary, targets=(*base.targets, south), starts=base.starts,
                  target_names=("east", "west", "south"))


WORLD_20HZ_500_3 = describe(WorldConfig(frame_rate_hz=20.0, reward_target=500.0), three_target_course(), BOATS)


def test_the_config_takes_the_worlds_values():
    config = AgentConfig(m=7).in_world(WORLD_20HZ_500_3)
    assert (config.turn_rate_radps, config.target_reward, config.targets_per_round) == (
        pytest.approx(math.radians(20.0)), 500.0, 3)
    assert config.m == 7 and config.missing_world == []
    assert AgentConfig().missing_world == ["turn_rate_radps", "target_reward", "targets_per_round"]


def test_a_config_of_another_world_is_refused_naming_both_values():
    config = AgentConfig(m=7).in_world(PAPER_WORLD)
    with pytest.raises(WorldMismatch) as info:
        config.in_world(WORLD_20HZ_500_3)
    assert str(info.value) == (
        f"turn_rate_radps: the world says {WORLD_20HZ_500_3.turn_rate_radps!r}, the agent config (turn_rate_radps) "
        f"says {PAPER_WORLD.turn_rate_radps!r}; "
        "reward_target: the world says 500.0, the agent config (target_reward) says 1000.0; "
        "targets_per_round: the world says 3, the agent config (targets_per_round) says 2")
    assert config.in_world(PAPER_WORLD) == config


def test_an_agent_needs_the_world():
    with pytest.raises(ValueError, match=r"AgentConfig has no world: \['turn_rate_radps', 'target_reward', "
                                         r"'targets_per_round'\] unset"):
        SharedAgent(AgentConfig(), BOATS, ["teacher"], 4)


@pytest.mark.parametrize("world, counted", [(WORLD_20HZ_500_3, [1, 1, 2]), (PAPER_WORLD, [0, 0, 1])])
def test_targets_are_counted_at_the_worlds_target_reward(world, counted):
    agent = SharedAgent(AgentConfig(m=5).in_world(world), BOATS, ["teacher"], 4)
    rng = np.random.default_rng(0)
    targets = []
    for teacher_reward in (500.0, 499.9, 1000.0):
        agent.step(rng.normal(size=(3, 4)), [teacher_reward, 0.0, 0.0], [1, 1, 1])
        targets.append(int(agent.targets[0]))
    assert targets == counted


@pytest.mark.parametrize("course, released_at", [(three_target_course(), 30), (default_course(), 20)])
def test_a_round_is_one_visit_of_every_target_of_the_course(course, released_at):
    world = describe(WorldConfig(reward_target=500.0), course, BOATS)
    config = AgentConfig(m=3, teach_rounds=1, total_steps=1000).in_world(world)
    agent = SharedAgent(config, BOATS, ["teacher"], 4)
    rng = np.random.default_rng(1)
    changes = []
    for step in range(1, 61):
        reward = 500.0 if step % 10 == 0 else -1.0  # a target every 10th frame
        decision = agent.step(rng.normal(size=(3, 4)), [reward, -1.0, -1.0], [1, 1, 1])
        if decision.phase_change is not None:
            changes.append((decision.phase_change.step, decision.phase))
    assert changes[0] == (released_at, Phase.TEACH)
    assert changes[1] == (2 * released_at, Phase.ANCHOR)


def test_a_checkpoint_of_another_world_is_refused_naming_both_values(tmp_path):
    path = tmp_path / "agent.npz"
    SharedAgent(AgentConfig(m=5).in_world(PAPER_WORLD), BOATS, ["teacher"], 4).save(path)
    before = path.read_bytes()
    with pytest.raises(CheckpointMismatch) as info:
        SharedAgent.load(path, AgentConfig(m=5).in_world(WORLD_20HZ_500_3), BOATS, ["teacher"], 4)
    message = str(info.value)
    assert "trained in another world: " in message
    assert (f"turn_rate_radps = {PAPER_WORLD.turn_rate_radps!r} in the file, {WORLD_20HZ_500_3.turn_rate_radps!r} "
            "in this world") in message
    assert "target_reward = 1000.0 in the file, 500.0 in this world" in message
    assert "targets_per_round = 2 in the file, 3 in this world" in message
    assert path.read_bytes() == before
    # In its own world it loads.
    assert SharedAgent.load(path, AgentConfig(m=5).in_world(PAPER_WORLD), BOATS, ["teacher"], 4).step_count == 0


def test_checkpoints_start_fresh_resume_and_save(tmp_path):
    config = AgentConfig(m=5, measure_every_steps=2).in_world(PAPER_WORLD)
    path = tmp_path / "agent.npz"
    checkpoints = Checkpoints(str(path), interval_steps=3, resume=True)
    assert not checkpoints.resumes
    agent = checkpoints.start(config, BOATS, ["teacher"], 4)
    assert [checkpoints.due(s) for s in (1, 2, 3, 6)] == [False, False, True, True]
    agent.step(np.zeros((3, 4)), [1.0, 2.0, 3.0], [1, 1, 1])
    assert checkpoints.save(agent) == (True, f"saved step 1 to {path}")
    assert checkpoints.resumes
    resumed = checkpoints.start(config, BOATS, ["teacher"], 4)
    assert resumed.step_count == 1 and resumed.summed_reward.window_sum == 6.0
    with pytest.raises(CheckpointMismatch, match="m = 5 in the file, 6 expected"):
        checkpoints.start(AgentConfig(m=6).in_world(PAPER_WORLD), BOATS, ["teacher"], 4)
    assert not Checkpoints("", interval_steps=3).due(3)
    assert Checkpoints("").save(agent) == (False, "no checkpoint_path set")
    (tmp_path / "file").touch()  # a file where the checkpoint's folder would be
    ok, message = Checkpoints(str(tmp_path / "file" / "agent.npz")).save(agent)
    assert not ok and message.startswith(f"checkpoint to {tmp_path / 'file' / 'agent.npz'} failed: ")
