"""The Gymnasium and PettingZoo environments: API checkers, seeding, the World's rewards, episode end, spaces."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
import warnings

import gymnasium as gym
from gymnasium.utils.env_checker import check_env
import numpy as np
from pettingzoo.test import parallel_api_test
import pytest
from sail_agent.core import STRAIGHT, TURN_LEFT, TURN_RIGHT, yaw_rate_of_action
from sail_bringup.envs import ENV_ID, MAX_EPISODE_STEPS, SailingEnv, SailingParallelEnv, StartJitter, parallel_env
from sail_bringup.envs.spaces import apparent_wind_bounds_mps, observation_space
from sail_perception.core import NearnessFourier, PerceptionConfig
from sail_sim.core import World, WorldConfig

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "imitate_teacher.py"


def rollout(env, seed: int, n_steps: int, action_seed: int = 0):
    """Observations, rewards and infos of ``n_steps`` seeded random actions (stopping at the episode's end)."""
    rng = np.random.default_rng(action_seed)
    obs, info = env.reset(seed=seed)
    observations, rewards, infos = [obs], [], [info]
    for _ in range(n_steps):
        obs, reward, terminated, truncated, info = env.step(int(rng.integers(3)))
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards), infos


def test_registered_with_its_time_limit():
    spec = gym.spec(ENV_ID)
    assert spec.max_episode_steps == MAX_EPISODE_STEPS == 3000
    env = gym.make(ENV_ID)
    assert isinstance(env.unwrapped, SailingEnv) and isinstance(env, gym.wrappers.TimeLimit)


def test_check_env_passes_without_warnings():
    env = gym.make(ENV_ID)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)  # the rgb_array mode too, through the spec


def test_parallel_api_test_passes_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(parallel_env(start_jitter=StartJitter(), max_episode_steps=400), num_cycles=500)


def test_same_seed_same_trajectory_and_different_seed_different_start():
    env = SailingEnv(start_jitter=StartJitter(), teacher_actions=True)
    obs_a, rewards_a, infos_a = rollout(env, seed=7, n_steps=300)
    obs_b, rewards_b, infos_b = rollout(env, seed=7, n_steps=300)
    assert np.array_equal(obs_a, obs_b) and np.array_equal(rewards_a, rewards_b)
    assert [i["teacher_action"] for i in infos_a] == [i["teacher_action"] for i in infos_b]
    starts = {tuple(env.reset(seed=s)[1]["pose"]) for s in range(5)}
    assert len(starts) == 5
    for x, y, _ in starts:  # within the jitter's disc about the course's first start
        assert math.hypot(x - env.fleet.course.starts[0, 0], y - env.fleet.course.starts[0, 1]) <= 5.0


def test_without_jitter_every_seed_starts_at_the_course_start():
    env = SailingEnv()
    for seed in (0, 1, 2):
        _, info = env.reset(seed=seed)
        assert np.array_equal(info["pose"], env.fleet.course.starts[0])


def test_seed_drives_the_world_wind_variation():
    env = SailingEnv(world_config=WorldConfig(wind_gust_std_fraction=0.2, wind_shift_std_deg=10.0))
    first = [rollout(env, seed=s, n_steps=200)[0][-1] for s in (3, 3, 4)]
    assert np.array_equal(first[0], first[1]) and not np.array_equal(first[0], first[2])


def test_observations_rewards_and_events_are_the_worlds():
    """The environment against a World, a perception and the action mapping called directly, through a contact."""
    config = WorldConfig()
    env = SailingEnv(world_config=config, start_jitter=StartJitter(), terminate_on_contact=False)
    obs, info = env.reset(seed=11)
    world = World(config, env.fleet.course, ("boat",))
    world.place_boat(0, *info["pose"])
    perception = NearnessFourier(PerceptionConfig(n_rays=config.n_rays))
    rng = np.random.default_rng(5)
    events = set()
    for _ in range(400):
        o = world.observe()
        assert np.array_equal(obs, perception.state(o.target_ranges[0], o.boundary_ranges[0],
                                                    o.apparent_wind_body[0], dtype=np.float32))
        action = int(rng.choice(3, p=[0.2, 0.6, 0.2]))
        obs, reward, terminated, _, info = env.step(action)
        result = world.step(yaw_rate_of_action(np.array([action]), config.max_yaw_rate_radps))
        assert reward == result.reward[0] and info["events"] == tuple(result.events(0))
        events |= set(info["events"])
        assert terminated == bool(result.round_complete[0])
    assert "boundary_contact" in events  # the check went through a contact


def test_action_mapping_turns_by_the_worlds_turn_rate():
    config = WorldConfig(max_turn_deg_per_frame=2.0)
    env = SailingEnv(world_config=config)
    for action, turn_deg in ((TURN_LEFT, 2.0), (STRAIGHT, 0.0), (TURN_RIGHT, -2.0)):
        _, info = env.reset(seed=0)
        yaw0 = info["pose"][2]
        _, _, _, _, info = env.step(action)
        assert math.degrees(info["pose"][2] - yaw0) == pytest.approx(turn_deg, abs=1e-9)
        assert yaw_rate_of_action(action, config.max_yaw_rate_radps) == pytest.approx(math.radians(turn_deg) * 40)
    for bad in (3, -1, 1.5, "left"):
        with pytest.raises(ValueError):
            env.step(bad)


def test_a_boundary_contact_ends_the_episode_unless_asked_not_to():
    """From the default start, sailing straight meets the south shore."""
    for terminate in (True, False):
        env = SailingEnv(terminate_on_contact=terminate)
        env.reset(seed=0)
        frames = 0
        while frames < 1000:
            _, reward, terminated, truncated, info = env.step(STRAIGHT)
            frames += 1
            assert terminated is ("boundary_contact" in info["events"] and terminate)
            if "boundary_contact" in info["events"]:
                break
        assert reward == -10000.0 and terminated is terminate and truncated is False
        assert frames == info["frame"] < 1000
        if not terminate:  # the boat stays, can turn away, and the episode goes on
            _, reward, terminated, _, _ = env.step(TURN_LEFT)
            assert not terminated and reward == -1.0


def test_a_round_completed_ends_the_episode():
    env = SailingEnv(teacher_actions=True)
    _, info = env.reset(seed=0)
    total, targets = 0.0, 0
    for _ in range(MAX_EPISODE_STEPS):
        _, reward, terminated, truncated, info = env.step(info["teacher_action"])
        total += reward
        targets += "target_reached" in info["events"]
        if terminated or truncated:
            break
    assert terminated and not truncated and reward == 1000.0
    assert info["events"] == ("target_reached", "round_complete") and info["rounds_completed"] == 1
    assert targets == 2 and total == 2 * 1000.0 - (info["frame"] - 2)


def test_gymnasium_make_truncates_at_max_episode_steps():
    env = gym.make(ENV_ID, max_episode_steps=20)
    env.reset(seed=0)
    for step in range(1, 21):
        _, _, terminated, truncated, _ = env.step(TURN_LEFT)
        assert truncated == (step == 20) and not terminated


def test_parallel_agents_leave_when_done_and_their_boats_are_anchored():
    env = SailingParallelEnv(max_episode_steps=300)
    obs, infos = env.reset(seed=0)
    assert env.agents == ["teacher", "robot1", "robot2"] and set(obs) == set(infos) == set(env.agents)
    assert [i["pose"][0] for i in infos.values()] == [0.0, -25.0, 25.0]  # each at its own course start
    done_at = {}
    for step in range(1, 301):
        actions = {a: STRAIGHT for a in env.agents}
        _, rewards, terminations, truncations, infos = env.step(actions)
        for agent in actions:
            if terminations[agent] or truncations[agent]:
                done_at[agent] = (step, terminations[agent], infos[agent]["pose"])
        if not env.agents:
            break
    assert set(done_at) == {"teacher", "robot1", "robot2"}
    for agent, (step, terminated, pose) in done_at.items():  # straight on: each meets the south shore
        assert terminated and step < 300
        assert np.array_equal(env.world.observe().pose[env.possible_agents.index(agent)], pose)  # anchored


def test_parallel_truncation_and_the_worlds_rewards():
    env = SailingParallelEnv(max_episode_steps=50, terminate_on_contact=False)
    env.reset(seed=1)
    world = World(WorldConfig(), env.fleet.course)
    for step in range(1, 51):
        actions = {"teacher": TURN_LEFT, "robot1": STRAIGHT, "robot2": TURN_RIGHT}
        _, rewards, terminations, truncations, _ = env.step(actions)
        result = world.step(yaw_rate_of_action(np.array([0, 1, 2]), world.config.max_yaw_rate_radps))
        assert list(rewards.values()) == list(result.reward)
        assert all(t == (step == 50) for t in truncations.values()) and not any(terminations.values())
    assert env.agents == []


def test_parallel_seeding():
    env = SailingParallelEnv(start_jitter=StartJitter())
    poses = [np.array([i["pose"] for i in env.reset(seed=s)[1].values()]) for s in (2, 2, 3)]
    assert np.array_equal(poses[0], poses[1]) and not np.array_equal(poses[0], poses[2])


def test_observation_bounds_hold_on_the_edge_of_the_velocity_set():
    """The invariant of apparent_wind_bounds_mps: from 0 <= u <= U, |v| <= W a frame stays inside, any heading."""
    config = WorldConfig()
    low, high = apparent_wind_bounds_mps(config)
    w = config.true_wind_speed_mps
    u_max = -low[0] - w
    world = World(config, boat_names=("boat",))
    for yaw in np.linspace(-math.pi, math.pi, 24, endpoint=False):
        for u, v in ((u_max, w), (u_max, -w), (w, w), (0.999 * w, -w), (0.0, w), (u_max, 0.0)):
            world.place_boat(0, 0.0, 0.0, yaw, (u, v))
            world.step(np.zeros(1))
            u1, v1 = world.observe().velocity_body[0]
            assert 0.0 <= u1 <= u_max and abs(v1) <= w
    space = observation_space(config, PerceptionConfig())
    assert space.shape == (72,) and space.dtype == np.float32 and np.all(np.isfinite(space.low))
    gusty = observation_space(WorldConfig(wind_gust_std_fraction=0.1), PerceptionConfig())
    assert np.isinf(gusty.low[-2:]).all() and np.isinf(gusty.high[-2:]).all() and np.isfinite(gusty.low[:-2]).all()


def test_the_extreme_states_are_in_the_space():
    """Nearness 1 on every ray (a0 at its bound) with the apparent wind at each corner of its box."""
    config, perception_config = WorldConfig(), PerceptionConfig()
    space = observation_space(config, perception_config)
    perception = NearnessFourier(perception_config)
    low, high = apparent_wind_bounds_mps(config)
    zeros, misses = np.zeros(360), np.full(360, np.inf)
    for wind in ((low[0], low[1]), (low[0], high[1]), (high[0], low[1]), (high[0], high[1])):
        for target, boundary in ((zeros, zeros), (misses, misses), (zeros, misses)):
            state = perception.state(target, boundary, np.array(wind), dtype=np.float32)
            assert space.contains(state)
    assert perception.state(zeros, zeros, np.zeros(2), dtype=np.float32)[0] == np.float32(0.5)


def test_observations_stay_in_the_space_over_a_round():
    env = SailingEnv(teacher_actions=True, terminate_on_contact=False)
    obs, info = env.reset(seed=0)
    for _ in range(1400):  # the teacher's first round: both targets, tacks upwind, runs downwind
        assert env.observation_space.contains(obs)
        obs, _, terminated, _, info = env.step(info["teacher_action"])
        if terminated:
            break
    assert terminated


def test_perception_must_use_the_worlds_rays():
    with pytest.raises(ValueError, match="n_rays"):
        SailingEnv(world_config=WorldConfig(n_rays=720), perception_config=PerceptionConfig(n_rays=360))
    assert SailingEnv(world_config=WorldConfig(n_rays=120)).observation_space.shape == (72,)


def test_rgb_array_render():
    env = SailingEnv(render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    for _ in range(80):
        env.step(STRAIGHT)
    moved = env.render()
    assert moved.shape == first.shape and not np.array_equal(moved, first)
    assert SailingEnv().render() is None
    with pytest.raises(ValueError):
        SailingEnv(render_mode="human")


def test_the_imitation_example_runs_and_prints_its_figures(capsys):
    spec = importlib.util.spec_from_file_location("imitate_teacher", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    results = example.main(["--steps", "600", "--dagger-rounds", "1", "--dagger-steps", "300", "--episodes", "1",
                            "--max-episode-steps", "400"])
    printed = capsys.readouterr().out
    assert list(results) == ["teacher", "random", "clone (BC)", "clone (DAgger 1)"]
    for name, figures in results.items():
        assert name in printed and math.isfinite(figures["mean_reward"]) and figures["episodes"] == 1
        assert 1 <= figures["mean_length"] <= 400
    assert results["teacher"]["contacts"] == 0 and results["random"]["contacts"] == 1
