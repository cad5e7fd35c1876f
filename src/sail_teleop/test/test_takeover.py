"""The teacher's supervision of the robots on sail_sim's default course: the shore margin worked by hand on
axis-aligned cases, who is taken over and when, for how long, the teacher's actions, the robot that makes no
progress, and the state that a resumed run takes back."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from sail_sim.core import World, WorldConfig, default_course
from sail_teleop.core.autopilot import LEFT, RIGHT, STRAIGHT, Autopilot, AutopilotConfig
from sail_teleop.core.takeover import Takeover, progress_frames, shore_margins

WORLD = WorldConfig()
COURSE = default_course()
ROBOTS = (1, 2)
EAST, SOUTH = 0.0, -math.pi / 2
# The lookahead off: a circling robot, fast on a reach, never counts as heading for the shore.
CIRCLING = AutopilotConfig(takeover_lookahead_s=0.0, takeover_no_progress_s=10.0)


def fresh_world() -> World:
    """The default course's three boats, the teacher anchored out of the way at its start."""
    world = World(WORLD, COURSE)
    world.set_anchored(0, True)
    return world


def act(takeover: Takeover, obs, allowed: bool, own=(STRAIGHT, STRAIGHT, STRAIGHT)):
    """One call of ``act`` on the robots' own choices ``own``: (actions, taught)."""
    actions = np.array(own, dtype=np.int64)
    taught = np.ones(3, dtype=np.bool_)  # act must clear it
    takeover.act(obs, allowed, actions, taught)
    return actions, taught


def rates(actions) -> np.ndarray:
    return np.array([[WORLD.max_yaw_rate_radps, 0.0, -WORLD.max_yaw_rate_radps][a] for a in actions])


# --- the shore margin --------------------------------------------------------------------------------------


@pytest.mark.parametrize("pose, velocity, expected", [
    # x = 100 is 10 m ahead; the rays at +-10, +-20 deg meet it further away. At rest: need 8 m.
    ((90.0, 0.0, EAST), (0.0, 0.0), 10.0 - 8.0),
    # 4 m/s for 3 s: need 12 m.
    ((90.0, 0.0, EAST), (4.0, 0.0), 10.0 - 12.0),
    # body velocity (3, 4): 5 m/s, need 15 m; the speed counts, not the surge alone.
    ((90.0, 0.0, EAST), (3.0, 4.0), 10.0 - 15.0),
    # mid-lake along the lake: x = 100 is 100 m ahead, the +-20 deg rays meet it at 100 / cos 20 m.
    ((0.0, 0.0, EAST), (0.0, 0.0), 100.0 - 8.0),
    # the south shore y = -40 4 m ahead; straight at the shore.
    ((0.0, -36.0, SOUTH), (0.0, 0.0), 4.0 - 8.0),
    # the west shore 2 m astern does not count; the -20 deg ray meets the south shore at 20 / sin 20 m, nearer
    # than the -10 deg one (20 / sin 10), the bow ray (198 m to x = 100) and the +20 deg one (60 / sin 20).
    ((-98.0, -20.0, EAST), (0.0, 0.0), 20.0 / math.sin(math.radians(20.0)) - 8.0),
])
def test_the_margin_is_the_free_distance_across_the_bow_less_the_distance_needed(pose, velocity, expected):
    world = fresh_world()
    world.place_boat(1, *pose, velocity_body_mps=velocity)
    world.place_boat(2, 0.0, 0.0, EAST)
    takeover = Takeover(COURSE, WORLD, ROBOTS)
    margins = takeover.margins(world.observe())
    assert margins.shape == (2,)
    assert margins[0] == pytest.approx(expected, abs=1e-9)
    assert margins[1] == pytest.approx(92.0, abs=1e-9)


def test_the_rays_across_the_bow_see_the_shore_to_one_side():
    """(10, 30) heading east, 5 m below the notch's east edge y = 30 + x / 2: the bow ray runs parallel to the
    north shore to x = 100 (90 m), the +20 and +10 deg rays meet y = 40 at 10 / sin 20 and 10 / sin 10 m (they
    climb slower than the notch's edge, so miss it), the others meet x = 100 beyond 90 m."""
    world = fresh_world()
    world.place_boat(1, 10.0, 30.0, EAST)
    world.place_boat(2, 0.0, 0.0, EAST)
    takeover = Takeover(COURSE, WORLD, ROBOTS)
    margin = takeover.margins(world.observe())[0]
    assert margin == pytest.approx(10.0 / math.sin(math.radians(20.0)) - 8.0, abs=1e-9)


def test_the_margin_kernel_on_a_square():
    """A 20 m square about the origin, one ray (straight ahead): the free distance to x = 10 less the need."""
    square = np.array([[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]])
    poses = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 5.0, math.pi / 2]])
    velocities = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 0.0]])
    margins = np.full(2, np.nan)
    shore_margins(poses, velocities, np.array([1, 2]), square, (2.0, 1.0, 0.0), 1, margins)
    np.testing.assert_allclose(margins, [6.0 - 4.0, 5.0 - 1.0], rtol=0, atol=1e-12)


def test_the_progress_kernel_counts_frames_without_coming_a_metre_nearer():
    aims = np.array([[0.0, 0.0], [100.0, 0.0]])
    best = np.full(1, np.inf)
    since = np.full((1, 2), -1, dtype=np.int64)
    rows, counts = np.array([0]), []
    for x, target in ((50.0, 0), (49.5, 0), (49.1, 0), (48.9, 0), (48.5, 0), (60.0, 0), (60.0, 1), (60.0, 1)):
        progress_frames(np.array([[x, 0.0, 0.0]]), rows, np.array([target]), aims, best, since)
        counts.append((int(since[0, 0]), int(since[0, 1]), float(best[0])))
    assert counts == [(0, 0, 50.0), (1, 0, 50.0), (2, 0, 50.0), (0, 0, 48.9), (1, 0, 48.9), (2, 0, 48.9),
                      (0, 1, 40.0), (1, 1, 40.0)]


# --- who is taken over, and when ---------------------------------------------------------------------------


def test_a_robot_in_trouble_is_taken_over_only_while_allowed():
    world = fresh_world()
    world.place_boat(1, 95.0, 0.0, EAST, target_index=1)  # 5 m from the shore, heading at it
    world.place_boat(2, 0.0, 0.0, EAST)
    takeover = Takeover(COURSE, WORLD, ROBOTS)
    obs = world.observe()
    actions, taught = act(takeover, obs, allowed=False, own=(RIGHT, LEFT, LEFT))
    assert actions.tolist() == [RIGHT, LEFT, LEFT] and not taught.any()
    assert (takeover.in_control, takeover.takeovers, takeover.frames_in_control) == (-1, 0, 0)

    teacher = Autopilot(COURSE, WORLD, AutopilotConfig())
    teacher.target_index = 1  # aimed at the robot's own target
    actions, taught = act(takeover, obs, allowed=True, own=(RIGHT, LEFT, LEFT))
    assert taught.tolist() == [False, True, False]
    assert actions.tolist() == [RIGHT, teacher.act(obs, 1), LEFT]
    assert (takeover.in_control, takeover.takeovers, takeover.frames_in_control) == (1, 1, 1)


def test_the_teachers_actions_are_an_autopilots_aimed_at_the_robots_target():
    """Sailed frame after frame, the robot taken over gets exactly the actions of an Autopilot of its own
    that sees the same observations, and the others keep their own choices."""
    world = fresh_world()
    world.place_boat(1, 92.0, 20.0, EAST, velocity_body_mps=(3.0, 0.0), target_index=1)
    world.place_boat(2, -20.0, 0.0, EAST)
    takeover = Takeover(COURSE, WORLD, ROBOTS)
    teacher = Autopilot(COURSE, WORLD, AutopilotConfig())
    teacher.target_index = 1
    sailed = []
    for _ in range(150):  # within the hold: the teacher keeps the robot throughout
        obs = world.observe()
        expected = teacher.act(obs, 1)
        actions, taught = act(takeover, obs, allowed=True, own=(STRAIGHT, LEFT, RIGHT))
        assert taught.tolist() == [False, True, False]
        assert actions[0] == STRAIGHT and actions[2] == RIGHT
        assert actions[1] == expected
        sailed.append(int(actions[1]))
        world.step(rates(actions))
    assert takeover.takeovers == 1 and takeover.frames_in_control == 150
    assert set(sailed) != {LEFT}  # the teacher's hands, not the robot's own choice
    assert teacher.state() == takeover.pilots[1].state()


def test_the_teacher_keeps_a_robot_exactly_hold_frames_once_it_is_out_of_trouble():
    world = fresh_world()
    world.place_boat(2, 0.0, 0.0, EAST)
    world.place_boat(1, 95.0, 0.0, EAST)
    takeover = Takeover(COURSE, WORLD, ROBOTS)
    assert takeover.hold_frames == round(AutopilotConfig().takeover_hold_s * WORLD.frame_rate_hz) == 200
    _, taught = act(takeover, world.observe(), allowed=True)
    assert taught[1]
    world.place_boat(1, -20.0, 0.0, EAST)  # out of trouble from the next frame on
    held = [taught[1]]
    for _ in range(250):
        _, taught = act(takeover, world.observe(), allowed=True)
        held.append(bool(taught[1]))
        assert not taught[[0, 2]].any()
    assert held == [True] * 200 + [False] * 51
    assert (takeover.in_control, takeover.takeovers, takeover.frames_in_control) == (-1, 1, 200)


def test_a_robot_still_in_trouble_is_kept_beyond_the_hold():
    world = fresh_world()
    world.place_boat(2, 0.0, 0.0, EAST)
    takeover = Takeover(COURSE, WORLD, ROBOTS)
    for _ in range(260):
        world.place_boat(1, 95.0, 0.0, EAST)  # put back in trouble every frame
        _, taught = act(takeover, world.observe(), allowed=True)
        assert taught.tolist() == [False, True, False]
    world.place_boat(1, -20.0, 0.0, EAST)
    _, taught = act(takeover, world.observe(), allowed=True)
    assert not taught.any()
    assert (takeover.takeovers, takeover.frames_in_control) == (1, 260)


def test_one_robot_at_a_time_the_nearer_the_shore_first_then_the_other():
    world = fresh_world()
    world.place_boat(1, 95.0, 0.0, EAST)  # margin 5 - 8 = -3
    world.place_boat(2, 0.0, -36.0, SOUTH)  # margin 4 - 8 = -4: first
    takeover = Takeover(COURSE, WORLD, ROBOTS)
    np.testing.assert_allclose(takeover.margins(world.observe()), [-3.0, -4.0], atol=1e-9)
    _, taught = act(takeover, world.observe(), allowed=True)
    assert taught.tolist() == [False, False, True]
    world.place_boat(2, 0.0, 0.0, EAST)  # clear, while robot1 stays in trouble
    for _ in range(199):
        _, taught = act(takeover, world.observe(), allowed=True)
        assert taught.tolist() == [False, False, True]
    _, taught = act(takeover, world.observe(), allowed=True)  # robot2 given back, robot1 taken in the same frame
    assert taught.tolist() == [False, True, False]
    assert (takeover.in_control, takeover.takeovers, takeover.frames_in_control) == (1, 2, 201)


def test_the_boat_with_the_smaller_margin_is_taken_whatever_its_index():
    world = fresh_world()
    world.place_boat(1, 0.0, -37.0, SOUTH)  # margin 3 - 8 = -5: first
    world.place_boat(2, 95.0, 0.0, EAST)  # margin -3
    takeover = Takeover(COURSE, WORLD, ROBOTS)
    _, taught = act(takeover, world.observe(), allowed=True)
    assert taught.tolist() == [False, True, False]


def test_anchored_robots_and_the_teacher_are_not_taken_over():
    world = fresh_world()
    world.place_boat(0, 96.0, 0.0, EAST)  # the teacher's own boat in trouble: not a robot
    world.place_boat(1, 95.0, 0.0, EAST)
    world.set_anchored(1, True)  # in trouble but anchored
    world.place_boat(2, 0.0, 0.0, EAST)
    takeover = Takeover(COURSE, WORLD, ROBOTS)
    assert takeover.margins(world.observe())[0] < 0
    for _ in range(3):
        actions, taught = act(takeover, world.observe(), allowed=True, own=(LEFT, RIGHT, RIGHT))
        assert not taught.any() and actions.tolist() == [LEFT, RIGHT, RIGHT]
    world.set_anchored(1, False)
    _, taught = act(takeover, world.observe(), allowed=True)
    assert taught.tolist() == [False, True, False]


def test_a_robot_given_back_when_not_allowed_is_taken_anew_when_allowed_again():
    world = fresh_world()
    world.place_boat(1, 95.0, 0.0, EAST)
    world.place_boat(2, 0.0, 0.0, EAST)
    takeover = Takeover(COURSE, WORLD, ROBOTS)
    for _ in range(10):
        _, taught = act(takeover, world.observe(), allowed=True)
    actions, taught = act(takeover, world.observe(), allowed=False, own=(LEFT, LEFT, LEFT))
    assert not taught.any() and actions.tolist() == [LEFT, LEFT, LEFT] and takeover.in_control == -1
    _, taught = act(takeover, world.observe(), allowed=True)
    assert taught[1] and (takeover.takeovers, takeover.frames_in_control, takeover.held_frames) == (2, 11, 1)


def test_a_takeover_needs_a_robot_to_watch():
    with pytest.raises(ValueError, match="at least one robot"):
        Takeover(COURSE, WORLD, [])


# --- the robot that makes no progress ----------------------------------------------------------------------


def circling_world() -> World:
    """robot1 turning left for ever mid-lake (its target the east one, which it drifts away from); robot2 at
    rest mid-lake, anchored."""
    world = fresh_world()
    world.place_boat(1, -30.0, -10.0, EAST, target_index=0)
    world.place_boat(2, 30.0, -10.0, EAST)
    world.set_anchored(2, True)
    return world


def sail_circling(world: World, takeover: Takeover, frames: int, restart_at: int | None = None):
    """robot1 turning left until it is taken over (at most ``frames`` frames), ``takeover.restarted(1)`` before
    frame ``restart_at``; beside it, the progress count of the module's docstring by hand: (frame taken or None,
    frames without progress then, the taught mask then)."""
    aim = takeover.aims[0]
    best, since = math.inf, 0
    for frame in range(frames):
        if frame == restart_at:
            takeover.restarted(1)
            best = math.inf
        obs = world.observe()
        d = math.hypot(obs.pose[1, 0] - aim[0], obs.pose[1, 1] - aim[1])
        best, since = (d, 0) if d < best - 1.0 else (best, since + 1)
        assert takeover.margins(obs)[0] > 0.0  # never near the shore: the trouble is the lack of progress
        actions, taught = act(takeover, obs, allowed=True, own=(STRAIGHT, LEFT, STRAIGHT))
        if taught.any():
            return frame, since, taught
        world.step(rates(actions))
    return None, since, taught


def test_a_robot_that_circles_is_taken_over_after_takeover_no_progress_s():
    world = circling_world()
    takeover = Takeover(COURSE, WORLD, ROBOTS, CIRCLING)
    assert takeover.no_progress_frames == 400
    np.testing.assert_allclose(takeover.aims[0], [70.0, -4.5], atol=1e-6)  # the east target's pole
    taken_at, since, taught = sail_circling(world, takeover, 600)
    assert taken_at == 400 and since == 400 and taught.tolist() == [False, True, False]
    assert takeover.since[0, 0] == 0 and takeover.best_m[0] == math.inf  # its leg is measured anew
    assert takeover.takeovers == 1


def test_a_restarted_robot_counts_its_progress_from_its_new_start():
    world = circling_world()
    takeover = Takeover(COURSE, WORLD, ROBOTS, CIRCLING)
    taken_at, since, _ = sail_circling(world, takeover, 1200, restart_at=300)
    assert since == 400 and taken_at > 700  # 400 frames without progress after the restart, not 100


def test_a_robot_that_sails_at_its_target_is_not_lost():
    world = fresh_world()
    world.place_boat(1, -10.0, -4.5, math.pi, velocity_body_mps=(3.0, 0.0), target_index=1)  # west, off the wind
    world.place_boat(2, 30.0, -10.0, EAST)
    world.set_anchored(2, True)
    config = AutopilotConfig(takeover_lookahead_s=0.0, takeover_no_progress_s=1.0)
    takeover = Takeover(COURSE, WORLD, ROBOTS, config)
    assert takeover.no_progress_frames == 40
    start = world.observe().pose[1, 0]
    for _ in range(200):  # straight at the west target's pole, faster than 1 m a second
        actions, taught = act(takeover, world.observe(), allowed=True)
        assert not taught.any()
        world.step(rates(actions))
    assert start - world.observe().pose[1, 0] > 20.0
    assert 0 <= takeover.since[0, 0] < takeover.no_progress_frames and takeover.since[0, 1] == 1
    assert takeover.since[1, 0] == 199  # the anchored robot2 counts on (it is skipped, not forgotten)


# --- state and restore -------------------------------------------------------------------------------------


def test_state_through_json_restores_into_a_fresh_takeover_with_identical_actions():
    world = circling_world()
    world.set_anchored(2, False)
    world.place_boat(2, 95.0, 10.0, EAST, velocity_body_mps=(3.0, 0.0))  # heading for the east shore
    original = Takeover(COURSE, WORLD, ROBOTS, CIRCLING)
    own = (STRAIGHT, LEFT, STRAIGHT)
    for _ in range(150):  # robot2 is taken at once and is in the middle of its hold
        actions, taught = act(original, world.observe(), allowed=True, own=own)
        world.step(rates(actions))
    assert original.in_control == 2 and original.held_frames == 150
    saved = json.loads(json.dumps(original.state()))
    restored = Takeover(COURSE, WORLD, ROBOTS, CIRCLING)
    restored.restore(saved)
    assert restored.state() == original.state()
    unrestored = Takeover(COURSE, WORLD, ROBOTS, CIRCLING)
    differs = False
    boats_taught = set()
    for _ in range(700):
        obs = world.observe()
        actions, taught = act(original, obs, allowed=True, own=own)
        again, again_taught = act(restored, obs, allowed=True, own=own)
        other, other_taught = act(unrestored, obs, allowed=True, own=own)
        np.testing.assert_array_equal(again, actions)
        np.testing.assert_array_equal(again_taught, taught)
        differs |= not np.array_equal(other_taught, taught) or not np.array_equal(other, actions)
        boats_taught |= set(np.flatnonzero(taught).tolist())
        world.step(rates(actions))
    assert restored.state() == original.state()
    assert original.takeovers >= 2 and boats_taught == {1, 2}  # robot2 given back, then the lost robot1 taken
    assert differs  # what was restored decides the frames after it
