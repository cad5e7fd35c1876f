"""The referee and the chart from outside the world (``Referee``, ``Chart``) on what odometry carries, against
the world's own: every reward, event, target and float32 scan equal, frame for frame."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from sail_common.messages import set_yaw, yaw_of_quaternion
from sail_sim.core import (
    Chart,
    Referee,
    TrueWinds,
    World,
    WorldConfig,
    default_course,
    describe,
    wire_events,
    world_of,
)
from sail_sim.core.course import Course

BOATS = ("a", "b", "c", "d")


def through_quaternion(yaw: float) -> float:
    """The yaw a node reads back from the odom's quaternion (not always the world's to the bit)."""
    q = SimpleNamespace(x=0.0, y=0.0, z=0.0, w=0.0)
    set_yaw(q, yaw)
    return yaw_of_quaternion(q)


def commands(world: World, rng: np.random.Generator) -> np.ndarray:
    """Towards the current target's centre, the wind allowing, else a random turn: targets, contacts and stalls."""
    obs = world.observe()
    rate = world.config.max_yaw_rate_radps
    cmd = rng.choice([-rate, 0.0, rate], size=world.n_boats)
    for b in np.flatnonzero(rng.random(world.n_boats) < 0.7):
        centre = world.course.targets[obs.target_index[b]].mean(axis=0)
        bearing = math.atan2(centre[1] - obs.pose[b, 1], centre[0] - obs.pose[b, 0])
        error = (bearing - obs.pose[b, 2] + math.pi) % (2 * math.pi) - math.pi
        cmd[b] = rate * float(np.clip(error / math.radians(5.0), -1.0, 1.0))
    return cmd


def run_beside(world: World, frames: int, seed: int) -> np.ndarray:
    """Step ``world`` and judge and scan every frame from outside with the world description's course; returns
    the events counted (target, round, contact, stall) and asserts every output equal."""
    config, course = world_of(describe(world.config, world.course, world.boat_names))
    referee, chart = Referee(config, course, world.boat_names), Chart(course, config.n_rays)
    winds = TrueWinds(config.true_wind_map())
    rng = np.random.default_rng(seed)
    result, counts = None, np.zeros(4, dtype=int)
    for k in range(frames):
        obs = world.observe()
        winds.add(k, tuple(obs.true_wind_map))
        for b in range(world.n_boats):
            x, y, yaw = obs.pose[b, 0], obs.pose[b, 1], through_quaternion(float(obs.pose[b, 2]))
            reward, events = referee.judge(b, (x, y, yaw), tuple(obs.velocity_body[b]), winds.at(k - 1),
                                           bool(obs.anchored[b]))
            want = (0.0, []) if result is None else (
                result.reward[b], wire_events(result.events(b), world.course.target_names, obs.target_index[b]))
            assert (reward, events) == want, f"frame {k}, boat {b}"
            ranges = chart.ranges(x, y, yaw, int(referee.target_index[b])).astype(np.float32)
            assert np.array_equal(ranges[0], obs.target_ranges[b].astype(np.float32)), f"frame {k}, boat {b}"
            assert np.array_equal(ranges[1], obs.boundary_ranges[b].astype(np.float32)), f"frame {k}, boat {b}"
        np.testing.assert_array_equal(referee.target_index, obs.target_index)
        if k % 701 == 0:  # anchoring comes and goes
            b = int(rng.integers(world.n_boats))
            world.set_anchored(b, not world.anchored[b])
        result = world.step(commands(world, rng))
        counts += [result.target_reached.sum(), result.round_complete.sum(), result.boundary_contact.sum(),
                   result.stall.sum()]
    return counts


@pytest.mark.parametrize("resets, varying_wind", [(False, False), (True, False), (False, True), (True, True)])
def test_referee_and_chart_on_the_odometry_are_the_worlds_own(resets, varying_wind):
    config = WorldConfig(contact_resets_to_start=resets, wind_shift_std_deg=10.0 if varying_wind else 0.0,
                         wind_gust_std_fraction=0.3 if varying_wind else 0.0)
    counts = run_beside(World(config, default_course(), BOATS, seed=3), 4000, seed=int(resets) + 2 * varying_wind)
    assert (counts[[0, 2, 3]] > 0).all(), f"every kind of event must be judged: {counts}"


def test_a_first_pose_gets_nothing_and_a_held_boat_nothing_either():
    world = World(WorldConfig(), default_course(), ("a",))
    referee = Referee(world.config, world.course, ("a",))
    pose, wind = tuple(world.start_poses[0]), tuple(world.true_wind_map)
    assert referee.judge(0, pose, (0.0, 0.0), wind, False) == (0.0, [])
    # Stopped dead at its start, far from the boundary: no contact, and heading 67.5 deg off the wind no stall.
    assert referee.judge(0, pose, (0.0, 0.0), wind, False) == (world.config.reward_step, [])
    assert referee.judge(0, pose, (0.0, 0.0), wind, True) == (0.0, [])
    referee.reset()
    assert referee.judge(0, pose, (0.0, 0.0), wind, False) == (0.0, [])


def test_a_boat_nothing_puts_back_touches_where_its_track_crosses_the_boundary():
    box = [(0, 0), (100, 0), (100, 50), (0, 50)]
    course = Course(boundary=box, targets=([(80, 20), (90, 20), (90, 30), (80, 30)], [(10, 20), (20, 20), (20, 30),
                                                                                       (10, 30)]),
                    starts=[(50, 25, 0)], target_names=("east", "west"))
    config = WorldConfig()
    referee = Referee(config, course, ("a",))
    wind = tuple(config.true_wind_map())
    referee.judge(0, (50.0, 49.9, math.pi / 2), (2.0, 0.0), wind, False)
    # Out across the boundary and on, moving (a real boat is not put back): one contact, then latched.
    assert referee.judge(0, (50.0, 50.1, math.pi / 2), (2.0, 0.0), wind, False) == (config.reward_boundary,
                                                                                  ["boundary_contact"])
    assert referee.judge(0, (50.0, 50.3, math.pi / 2), (2.0, 0.0), wind, False) == (config.reward_step, [])
    # Into the east target, then the west one: the round complete.
    referee.judge(0, (79.9, 25.0, 0.0), (2.0, 0.0), wind, False)
    assert referee.judge(0, (80.1, 25.0, 0.0), (2.0, 0.0), wind, False) == (config.reward_target,
                                                                          ["target_reached:east"])
    referee.judge(0, (20.1, 25.0, math.pi), (2.0, 0.0), wind, False)
    assert referee.judge(0, (19.9, 25.0, math.pi), (2.0, 0.0), wind, False) == (
        config.reward_target, ["target_reached:west", "round_complete"])
    assert referee.rounds_completed.tolist() == [1] and referee.target_index.tolist() == [0]


def test_the_true_wind_of_a_frame_is_the_newest_at_or_before_its_stamp():
    winds = TrueWinds((1.0, 2.0), keep=3)
    assert winds.at(5) == (1.0, 2.0)
    for stamp in (10, 20, 30, 40):
        winds.add(stamp, (float(stamp), 0.0))
    assert winds.at(20) == (20.0, 0.0) and winds.at(35) == (30.0, 0.0) and winds.at(99) == (40.0, 0.0)
    assert winds.at(15) == (1.0, 2.0)  # frame 10 is no longer kept
    winds.clear()
    assert winds.at(40) == (1.0, 2.0)


def test_the_chart_refuses_a_target_the_course_has_not():
    chart = Chart(default_course(), 360)
    with pytest.raises(IndexError):
        chart.ranges(0.0, 0.0, 0.0, 2)
    inside = chart.ranges(70.0, 0.0, 0.3, 0)
    assert (inside[0] == 0.0).all() and np.isfinite(inside[1]).all()
