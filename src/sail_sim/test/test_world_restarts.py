"""The World's restarts (``WorldConfig.restart_every_rounds``) on the default course: a boat that completes its
N-th round since its start is seen in its target in that frame and put back within the jitter of its course
start, at rest, its rounds cleared, at the beginning of the next step, from the restarts' own seeded Generator;
anchored boats not until released; the same seed the same restarts; the wind's draws and a world without
restarts untouched; the restart draws resumed exactly through ``world_state``."""

from __future__ import annotations

from dataclasses import replace
import json
import math

import numpy as np
import pytest
from sail_sim.core import World, WorldConfig, default_course
from sail_sim.core.kernels import wrap_angle
from sail_sim.core.starts import jittered_start
from sail_sim.core.world import RESTART_SEED_WORD, restore_world_state, world_state

COURSE = default_course()
RESTARTS = WorldConfig(restart_every_rounds=2, restart_start_jitter_m=5.0, restart_heading_jitter_deg=45.0)
INSIDE = ((70.0, 0.0), (-70.0, 0.0))  # inside the east target (0) and the west one (1), the last of a round
STILL = np.zeros(3)
SOUTH = -math.pi / 2  # off the wind (from 22.5 deg): no stall at rest outranks a target's entry


def restart_rng(seed: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64([seed, RESTART_SEED_WORD]))


def complete_round(world: World, boat: int):
    """Put ``boat`` inside each of its targets in turn and step: the step result of the frame of its round."""
    results = []
    for x, y in INSIDE:
        world.place_boat(boat, x, y, SOUTH)
        results.append(world.step(STILL))
    assert results[0].target_reached[boat] and not results[0].round_complete[boat]
    assert results[1].round_complete[boat]
    return results[1]


def pose(world: World, boat: int) -> np.ndarray:
    return world.observe().pose[boat]


def sailed_from(world: World, boat: int, start, cmd=STILL) -> list[float]:
    """The pose ``boat`` reaches in the next frame of ``world`` with ``cmd``, from ``start`` (x, y, yaw) at rest: one
    frame of a copy of the world without restarts, in which the boat is put there."""
    copy = World(replace(world.config, restart_every_rounds=0), world.course, world.boat_names, seed=world.seed)
    restore_world_state(copy, *world_state(world))
    copy.place_boat(boat, *start)
    copy.step(cmd)
    return copy.observe().pose[boat].tolist()


def restart_frame(world: World, boat: int, rng: np.random.Generator) -> np.ndarray:
    """The step after ``boat``'s round, every boat still: it sails it from the varied start of ``rng``'s next draw
    (returned)."""
    c = world.config
    start = jittered_start(COURSE, world.start_poses[boat], c.restart_start_jitter_m, c.restart_heading_jitter_deg,
                           rng)
    expected = sailed_from(world, boat, start)
    world.step(STILL)
    assert pose(world, boat).tolist() == expected
    return start


def test_the_restart_seed_word():
    assert RESTART_SEED_WORD == 0x5EA7
    assert WorldConfig().restart_every_rounds == 0


def test_a_boat_completing_its_nth_round_is_put_within_the_jitter_of_its_start_at_rest():
    world, unrestarted = World(RESTARTS, COURSE), World(replace(RESTARTS, restart_every_rounds=0), COURSE)
    for w in (world, unrestarted):
        complete_round(w, 1)  # its first round: not due
    assert pose(world, 1)[0] < -60.0 and world.rounds_completed.tolist() == [0, 1, 0]
    assert world.restart_rng.bit_generator.state == restart_rng(0).bit_generator.state  # nothing drawn
    for w in (world, unrestarted):
        complete_round(w, 1)  # its second: due
    # the frame of the round is seen as without restarts: in the last target, the first one current
    obs = world.observe()
    assert obs.pose.tolist() == unrestarted.observe().pose.tolist()
    assert COURSE.inside_target(1, obs.pose[1, :2]).tolist() == [True] and obs.target_index.tolist() == [0, 0, 0]
    assert world.rounds_completed.tolist() == [0, 2, 0]
    assert world.restart_rng.bit_generator.state == restart_rng(0).bit_generator.state
    # the next step puts it back first, then sails it with that frame's command
    rng = restart_rng(0)
    x, y, yaw = jittered_start(COURSE, world.start_poses[1], 5.0, 45.0, rng)
    start = world.start_poses[1]
    assert 0.0 < math.hypot(x - start[0], y - start[1]) <= 5.0
    assert abs(math.remainder(yaw - start[2], 2.0 * math.pi)) <= math.radians(45.0)
    turn = np.array([0.0, RESTARTS.max_yaw_rate_radps, 0.0])
    expected = sailed_from(world, 1, (x, y, yaw), turn)
    for w in (world, unrestarted):
        w.step(turn)
    obs = world.observe()
    assert obs.pose[1].tolist() == expected
    assert expected[2] == wrap_angle(wrap_angle(yaw) + RESTARTS.max_yaw_rate_radps * RESTARTS.dt_s)
    assert obs.applied_yaw_rate_radps[1] == RESTARTS.max_yaw_rate_radps
    assert world.rounds_completed.tolist() == [0, 0, 0]
    assert obs.target_index.tolist() == [0, 0, 0]  # the first target, as after any round
    assert world.restart_rng.bit_generator.state == rng.bit_generator.state
    assert unrestarted.rounds_completed.tolist() == [0, 2, 0] and pose(unrestarted, 1)[0] < -60.0
    # the other boats sailed on from their starts, as in a world without restarts
    np.testing.assert_array_equal(obs.pose[[0, 2]], unrestarted.observe().pose[[0, 2]])


def test_without_jitter_a_restart_is_the_course_start_itself():
    world = World(replace(RESTARTS, restart_every_rounds=1, restart_start_jitter_m=0.0,
                          restart_heading_jitter_deg=0.0), COURSE)
    result = complete_round(world, 2)
    assert result.round_complete.tolist() == [False, False, True]  # the event of the round is reported
    assert pose(world, 2)[0] < -60.0 and world.rounds_completed.tolist() == [0, 0, 1]
    assert restart_frame(world, 2, restart_rng(0)).tolist() == world.start_poses[2].tolist()
    rng = restart_rng(0)
    rng.random(3)  # one draw: radius, angle, heading
    assert world.restart_rng.bit_generator.state == rng.bit_generator.state
    assert world.rounds_completed.tolist() == [0, 0, 0]


def test_every_boat_is_restarted_after_its_own_rounds_the_teachers_too():
    world = World(replace(RESTARTS, restart_every_rounds=1), COURSE)
    rng = restart_rng(0)
    for boat in (2, 0, 1, 2):
        complete_round(world, boat)
        assert world.rounds_completed[boat] == 1, boat
        restart_frame(world, boat, rng)
        assert world.rounds_completed.tolist() == [0, 0, 0], boat
    assert world.restart_rng.bit_generator.state == rng.bit_generator.state


def test_an_anchored_boat_is_not_restarted():
    """robot2 anchored inside its last target with its round's first target behind it: no round, no restart, in
    the frame robot1's round restarts robot1."""
    world = World(replace(RESTARTS, restart_every_rounds=1), COURSE)
    world.place_boat(2, *INSIDE[0], SOUTH)
    world.step(STILL)
    world.place_boat(2, *INSIDE[1], SOUTH)
    world.set_anchored(2, True)
    result = complete_round(world, 1)
    assert result.round_complete.tolist() == [False, True, False]
    restart_frame(world, 1, restart_rng(0))
    assert pose(world, 2).tolist() == [*INSIDE[1], SOUTH]
    assert world.target_index.tolist() == [0, 0, 1] and world.rounds_completed.tolist() == [0, 0, 0]


def test_a_boat_anchored_after_its_round_is_restarted_at_the_first_step_after_its_release():
    world = World(replace(RESTARTS, restart_every_rounds=1), COURSE)
    complete_round(world, 1)
    world.set_anchored(1, True)
    held = pose(world, 1).tolist()
    for _ in range(3):
        world.step(STILL)
    assert pose(world, 1).tolist() == held and world.rounds_completed.tolist() == [0, 1, 0]
    assert world.restart_rng.bit_generator.state == restart_rng(0).bit_generator.state
    world.set_anchored(1, False)
    restart_frame(world, 1, restart_rng(0))
    assert world.rounds_completed.tolist() == [0, 0, 0]


def test_a_step_refused_for_a_non_finite_command_restarts_nobody():
    world = World(replace(RESTARTS, restart_every_rounds=1), COURSE)
    complete_round(world, 1)
    before = world_state(world)
    with pytest.raises(ValueError, match="not finite"):
        world.step(np.array([0.0, 0.0, math.nan]))
    after = world_state(world)
    assert after[0] == before[0]
    for key, array in before[1].items():
        np.testing.assert_array_equal(after[1][key], array, err_msg=key)


def restart_poses(world: World, boats) -> list[list[float]]:
    """Each boat's round in turn, and its pose after the step that restarted it."""
    poses = []
    for boat in boats:
        complete_round(world, boat)
        world.step(STILL)
        poses.append(pose(world, boat).tolist())
    return poses


def test_the_same_seed_gives_the_same_restarts():
    config = replace(RESTARTS, restart_every_rounds=1, seed=7)
    boats = (1, 2, 1, 0)
    first = restart_poses(World(config, COURSE), boats)
    assert restart_poses(World(config, COURSE), boats) == first
    assert restart_poses(World(replace(config, seed=0), COURSE, seed=7), boats) == first
    other = restart_poses(World(replace(config, seed=8), COURSE), boats)
    assert all(a != b for a, b in zip(first, other, strict=True))


def test_the_winds_draws_are_not_touched_by_restarts():
    gusty = replace(RESTARTS, restart_every_rounds=1, wind_shift_std_deg=10.0, wind_gust_std_fraction=0.2, seed=3)
    worlds = (World(gusty, COURSE), World(replace(gusty, restart_every_rounds=0), COURSE))
    winds = ([], [])
    for boat in (1, 2, 1):
        for k, world in enumerate(worlds):
            complete_round(world, boat)
            for _ in range(5):
                world.step(STILL)
                winds[k].append(world.true_wind_map.tolist())
    assert winds[0] == winds[1] and len(set(map(tuple, winds[0]))) == len(winds[0])
    assert worlds[0].rng.bit_generator.state == worlds[1].rng.bit_generator.state
    assert worlds[1].restart_rng.bit_generator.state == restart_rng(3).bit_generator.state
    assert worlds[0].restart_rng.bit_generator.state != restart_rng(3).bit_generator.state


def test_world_state_resumes_the_restart_draws_exactly():
    config = replace(RESTARTS, restart_every_rounds=1, seed=4)
    world = World(config, COURSE)
    restart_poses(world, (1, 2))
    values, arrays = world_state(world)
    values = json.loads(json.dumps(values))
    assert set(values) == {"frame", "rng", "wind_shift_rad", "wind_gust_fraction", "restart_rng"}
    resumed = World(config, COURSE)
    restore_world_state(resumed, values, {k: v.copy() for k, v in arrays.items()})
    forgetful = World(config, COURSE)  # everything but the restart draws
    restore_world_state(forgetful, {**values, "restart_rng": restart_rng(4).bit_generator.state}, arrays)
    boats = (1, 0, 2)
    ahead = restart_poses(world, boats)
    assert restart_poses(resumed, boats) == ahead
    assert restart_poses(forgetful, boats) != ahead
    for a, b in zip(world_state(world), world_state(resumed), strict=True):
        assert a.keys() == b.keys()
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def sailed_states(config: WorldConfig) -> tuple[list, World]:
    """Each boat through two rounds in turn, 40 frames of seeded random turns after each: the world's state after
    every frame."""
    world = World(config, COURSE)
    turns = np.random.default_rng(11).integers(-1, 2, size=(6, 40, 3)) * config.max_yaw_rate_radps
    states = []

    def keep():
        values, arrays = world_state(world)
        states.append((json.dumps(values), {k: v.tobytes() for k, v in arrays.items()}))

    for k, boat in enumerate((1, 2, 0, 1, 2, 0)):
        for x, y in INSIDE:
            world.place_boat(boat, x, y, SOUTH)
            world.step(STILL)
            keep()
        for rates in turns[k]:
            world.step(rates)
            keep()
    return states, world


def test_restart_every_rounds_zero_changes_nothing_bit_for_bit():
    """With wind shifts and gusts: restarts off (whatever their jitter) are a world in which no restart ever falls
    due, bit for bit, frame by frame; on, the worlds part in the frame after the first round."""
    base = WorldConfig(wind_shift_std_deg=5.0, wind_gust_std_fraction=0.1, seed=2)
    off, world = sailed_states(base)
    assert world.rounds_completed.tolist() == [2, 2, 2]
    assert world.restart_rng.bit_generator.state == restart_rng(2).bit_generator.state
    assert sailed_states(replace(base, restart_start_jitter_m=50.0, restart_heading_jitter_deg=180.0))[0] == off
    assert sailed_states(replace(base, restart_every_rounds=1_000_000))[0] == off
    on, _ = sailed_states(replace(base, restart_every_rounds=1))
    assert on[:2] == off[:2] and on[2] != off[2]


@pytest.mark.parametrize("values, match", [
    ({"restart_every_rounds": -1}, "restart_every_rounds must be an int >= 0"),
    ({"restart_every_rounds": True}, "restart_every_rounds must be an int >= 0"),
    ({"restart_every_rounds": 1.0}, "restart_every_rounds must be an int >= 0"),
    ({"restart_start_jitter_m": -0.5}, "restart_start_jitter_m must be >= 0"),
    ({"restart_heading_jitter_deg": -1.0}, "restart_heading_jitter_deg must be >= 0"),
])
def test_a_bad_restart_setting_is_refused(values, match):
    with pytest.raises(ValueError, match=match):
        WorldConfig(**values)
