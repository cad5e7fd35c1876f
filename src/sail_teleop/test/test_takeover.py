"""The teacher's supervision of the robots on sail_sim's default course: the shore margin worked by hand on
axis-aligned cases, each robot's target followed from its poses and its progress counted, who is proposed and
when, for how long, with the teacher's actions, what is counted when a proposal is taken, and the state that a
resumed run takes back."""

from __future__ import annotations

from dataclasses import replace
import json
import math

import numpy as np
import pytest
from sail_sim.core import World, WorldConfig, default_course
from sail_teleop.core.autopilot import LEFT, RIGHT, STRAIGHT, Autopilot, AutopilotConfig
from sail_teleop.core.takeover import (
    NOBODY,
    TROUBLE_RAYS,
    Sighting,
    Takeover,
    follow_and_progress,
    shore_margins,
    watch,
)

WORLD = WorldConfig()
COURSE = default_course()
ROBOTS = (1, 2)
EAST, SOUTH, WEST = 0.0, -math.pi / 2, math.pi
# The limits the worked examples are worked with: need max(8 m, 3 s x speed) within +-20 deg of the bow, hold
# 5 s (200 frames), astray when not 20 m nearer its target within 30 s.
PILOT = AutopilotConfig(takeover_lookahead_s=3.0, takeover_min_distance_m=8.0, takeover_ahead_deg=20.0,
                        takeover_hold_s=5.0, takeover_no_progress_s=30.0, takeover_progress_m=20.0)
# The lookahead off: a circling robot, fast on a reach, never counts as heading for the shore; astray when not
# 1 m nearer within 10 s.
CIRCLING = AutopilotConfig(takeover_lookahead_s=0.0, takeover_min_distance_m=8.0, takeover_ahead_deg=20.0,
                           takeover_hold_s=5.0, takeover_no_progress_s=10.0, takeover_progress_m=1.0)
INSIDE_EAST = (70.0, 0.0)  # inside target 0 (x 60..80, y -15..15)
STATE_KEYS = {"in_control", "held_frames", "takeovers", "frames_in_control", "target", "mark_m", "since", "last_xy",
              "pilots"}


def fresh_world(config: WorldConfig = WORLD) -> World:
    """The default course's three boats, the teacher anchored out of the way at its start."""
    world = World(config, COURSE)
    world.set_anchored(0, True)
    return world


def watching(robots=ROBOTS, config: AutopilotConfig = PILOT) -> Takeover:
    return Takeover(COURSE, WORLD, robots, config)


class Taking:
    """Every frame's proposal of ``takeover`` taken, as the trainer takes them in ANCHOR: ``take(obs)`` is
    (boat, action), accepted as new when ``boat`` was not the one taken the frame before (``last``)."""

    def __init__(self, takeover: Takeover, last: int = -1):
        self.takeover, self.last = takeover, last

    def __call__(self, obs) -> tuple[int, int]:
        boat, action = self.takeover.propose(obs)
        if boat >= 0:
            self.takeover.accepted(boat, boat != self.last)
        self.last = boat
        return boat, action


def rates(actions) -> np.ndarray:
    return np.array([[WORLD.max_yaw_rate_radps, 0.0, -WORLD.max_yaw_rate_radps][a] for a in actions])


def sail(world: World, own, proposal: tuple[int, int]) -> np.ndarray:
    """Step the world one frame: every boat on its own action ``own``, the proposed robot on the teacher's."""
    actions = np.array(own, dtype=np.int64)
    boat, action = proposal
    if boat >= 0:
        actions[boat] = action
    world.step(rates(actions))
    return actions


def test_the_limits_are_the_ones_the_examples_are_worked_with():
    takeover = watching()
    assert (takeover.hold_frames, takeover.no_progress_frames) == (200, 1200)
    assert watching(config=CIRCLING).no_progress_frames == 400
    assert (TROUBLE_RAYS, NOBODY) == (5, (-1, -1))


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
    takeover = watching()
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
    margin = watching().margins(world.observe())[0]
    assert margin == pytest.approx(10.0 / math.sin(math.radians(20.0)) - 8.0, abs=1e-9)


def test_the_margin_kernel_on_a_square():
    """A 20 m square about the origin, one ray (straight ahead), limits (2 s, 1 m, 0 rad): the free distance to
    the square's side less the need, for the rows given only."""
    square = np.array([[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]])
    poses = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 5.0, math.pi / 2]])
    velocities = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 0.0]])
    margins = np.full(2, np.nan)
    shore_margins(poses, velocities, np.array([1, 2]), square, (2.0, 1.0, 0.0), 1, margins)
    np.testing.assert_allclose(margins, [6.0 - 4.0, 5.0 - 1.0], rtol=0, atol=1e-12)
    # the least distance rules when the lookahead asks less: 2 m/s for 0.5 s is 1 m, less than 3 m
    shore_margins(poses, velocities, np.array([1, 2]), square, (0.5, 3.0, 0.0), 1, margins)
    np.testing.assert_allclose(margins, [6.0 - 3.0, 5.0 - 3.0], rtol=0, atol=1e-12)


# --- each robot's target, followed from its poses, and its progress -----------------------------------------


SQUARES = (np.array([[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0],
                     [98.0, -2.0], [102.0, -2.0], [102.0, 2.0], [98.0, 2.0]]), np.array([0, 4, 8]))
SQUARE_AIMS = np.array([[0.0, 0.0], [100.0, 0.0]])  # the squares' centres


def follow_along(xs, progress_m: float) -> list[tuple[int, float, int]]:
    """Boat 1 at each x of ``xs`` along y = 0 in turn (boat 0, inside target 1 throughout, is not a row and changes
    nothing), through the follow kernel on SQUARES: (target, mark, since) after each."""
    target, mark, since = np.zeros(1, dtype=np.int64), np.full(1, np.inf), np.zeros(1, dtype=np.int64)
    counts = []
    for x in xs:
        poses = np.array([[100.0, 0.0, 0.0], [x, 0.0, 0.0]])
        follow_and_progress(poses, np.array([1]), SQUARES, SQUARE_AIMS, progress_m, target, mark, since)
        counts.append((int(target[0]), float(mark[0]), int(since[0])))
    return counts


def test_the_follow_kernel_moves_on_inside_the_current_target_and_counts_frames_without_progress():
    """Two 4 m squares about (0, 0) and (100, 0); progress is coming 1 m nearer than the mark, which each leg
    starts anew."""
    assert follow_along((50.0, 49.5, 49.0, 48.5, 100.0, 60.0, 1.0, 1.0, 40.0, 99.0, 99.5), 1.0) == [
        (0, 50.0, 0), (0, 50.0, 1),
        (0, 49.0, 0),  # exactly 1 m nearer: progress
        (0, 49.0, 1),
        (0, 49.0, 2),  # inside target 1, not its current one: nothing moves on
        (0, 49.0, 3),
        (1, 99.0, 0),  # inside target 0: on to target 1, its leg measured anew from 99 m
        (1, 99.0, 1),  # still inside target 0: no longer its target
        (1, 60.0, 0),
        (0, 99.0, 0),  # inside target 1: on to target 0 (a round), 99 m from its aim
        (0, 99.0, 1),  # 99.5 m: no nearer
    ]


def test_progress_is_counted_from_the_mark_not_from_the_nearest():
    """20 m of progress needed: nearer and nearer by less than 20 m a frame, the count goes on until 20 m
    nearer than the mark in all."""
    assert follow_along((60.0, 50.0, 45.0, 40.5, 40.0, 39.0, 20.0, 25.0, 0.5), 20.0) == [
        (0, 60.0, 0), (0, 60.0, 1), (0, 60.0, 2), (0, 60.0, 3),
        (0, 40.0, 0),  # 20 m nearer than the mark
        (0, 40.0, 1), (0, 20.0, 0), (0, 20.0, 1),
        (1, 99.5, 0),  # inside target 0: the new leg's mark is where it starts
    ]


def test_the_watch_kernel_judges_every_robot_and_picks_the_one_nearest_the_shore():
    """The 20 m square as the shore, the two small squares as targets, one ray ahead, need 1 m (limits (0 s, 1 m,
    0 rad, 1 m of progress, a jump beyond 5 m)), astray after 3 frames without progress. Rows: boat 1 held
    heading for the shore 0.5 m off (margin -0.5), turned away at frame 3 (margin 18.5); boat 2 held mid-square
    (margin 9); boat 3 sailing 1 m a frame at its target's aim (progress every frame, no jump). At frame 3 both
    held boats are astray and the one nearer the shore is picked. The current row: none, boat 1's, boat 2's, boat
    2's."""
    boundary = np.array([[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]])
    poses = np.array([[0.0, 0.0, 0.0], [9.5, 5.0, 0.0], [0.0, 5.0, 0.0], [-6.0, 0.0, 0.0]])
    velocities = np.zeros((4, 2))
    rows = np.array([1, 2, 3])
    chart = (boundary, SQUARES, SQUARE_AIMS)
    limits = np.array([0.0, 1.0, 0.0, 1.0, 5.0])
    memory = (np.zeros(3, dtype=np.int64), np.full(3, np.inf), np.zeros(3, dtype=np.int64), np.zeros(3),
              np.full((3, 2), np.nan))
    judged = []
    for frame, current in enumerate((-1, 0, 1, 1)):
        if frame == 3:
            poses[1, 2] = math.pi  # boat 1 turned away from the shore, 19.5 m to it
        poses[3, 0] = -6.0 + frame
        judged.append(watch((poses, velocities), rows, chart, limits, memory, 3, current))
    assert judged == [(False, 0), (True, 0), (False, 0), (True, 1)]
    np.testing.assert_allclose(memory[3], [18.5, 9.0, 12.0], rtol=0, atol=1e-12)
    assert memory[2].tolist() == [3, 3, 0] and memory[0].tolist() == [0, 0, 0]
    assert memory[1].tolist() == [math.hypot(9.5, 5.0), 5.0, 3.0]
    assert memory[4].tolist() == [[9.5, 5.0], [0.0, 5.0], [-3.0, 0.0]]  # where each row was at the last frame


def watch_along(points) -> list[tuple[int, float, int, list[float]]]:
    """Boat 1 at each (x, y) of ``points`` in turn, through the watch kernel on SQUARES inside a 400 m square, 20 m
    of progress needed, a jump beyond 5 m: (target, mark, since, last position) after each."""
    boundary = np.array([[-200.0, -200.0], [200.0, -200.0], [200.0, 200.0], [-200.0, 200.0]])
    limits = np.array([0.0, 1.0, 0.0, 20.0, 5.0])
    memory = (np.zeros(1, dtype=np.int64), np.full(1, np.inf), np.zeros(1, dtype=np.int64), np.zeros(1),
              np.full((1, 2), np.nan))
    seen = []
    for x, y in points:
        poses = np.array([[100.0, 0.0, 0.0], [x, y, 0.0]])
        watch((poses, np.zeros((2, 2))), np.array([1]), (boundary, SQUARES, SQUARE_AIMS), limits, memory, 1000, -1)
        seen.append((int(memory[0][0]), float(memory[1][0]), int(memory[2][0]), memory[4][0].tolist()))
    return seen


def test_the_watch_kernel_measures_the_progress_anew_after_a_jump():
    """A move beyond 5 m in one frame is the world putting the boat elsewhere: its mark is where it now is, even
    nearer the aim by less than the progress needed; a move of exactly 5 m (along x, or 3 and 4 m) is none."""
    assert watch_along([(50.0, 0.0), (50.0, 0.0), (55.0, 0.0), (60.5, 0.0), (60.5, 0.0), (45.0, 0.0),
                        (48.0, 4.0), (52.0, 7.0), (56.0, 11.0)]) == [
        (0, 50.0, 0, [50.0, 0.0]),  # the first frame: no position before it, the leg's mark
        (0, 50.0, 1, [50.0, 0.0]),
        (0, 50.0, 2, [55.0, 0.0]),  # 5 m: no jump
        (0, 60.5, 0, [60.5, 0.0]),  # 5.5 m: measured anew, farther from the aim
        (0, 60.5, 1, [60.5, 0.0]),
        (0, 45.0, 0, [45.0, 0.0]),  # 15.5 m nearer, less than 20 m of progress: measured anew all the same
        (0, 45.0, 1, [48.0, 4.0]),  # 3 and 4 m: 5 m, no jump
        (0, 45.0, 2, [52.0, 7.0]),
        (0, math.hypot(56.0, 11.0), 0, [56.0, 11.0]),  # 4 and 4 m: a jump
    ]


def sail_and_follow(config: WorldConfig, frames: int) -> tuple[list[int], list[int], list[int], World]:
    """Every boat sailed from its start by an Autopilot of its own (the proposals not taken), in a world of
    ``config``: after each frame's proposal the followed target of every robot is the World's target_index at
    that frame, and each new leg, and the leg of each robot the World restarted in the frame before, is measured
    from that frame's distance. Returns each robot's target changes, its targets reached by the World's referee,
    and its restarts."""
    world = fresh_world(config)
    world.set_anchored(0, False)
    pilots = [Autopilot(COURSE, config, PILOT) for _ in range(3)]
    takeover = Takeover(COURSE, config, ROBOTS, PILOT)
    changes, reached, restarts = [0, 0], [0, 0], [0, 0]
    due = np.zeros(2, dtype=bool)
    for _ in range(frames):
        obs = world.observe()
        before = takeover.target.copy()
        takeover.propose(obs)
        np.testing.assert_array_equal(takeover.target, obs.target_index[1:])
        for row in np.flatnonzero((takeover.target != before) | due):
            changes[row] += int(takeover.target[row] != before[row])
            restarts[row] += int(due[row])
            b = ROBOTS[row]
            aim = takeover.aims[takeover.target[row]]
            assert takeover.mark_m[row] == math.hypot(obs.pose[b, 0] - aim[0], obs.pose[b, 1] - aim[1])
            assert takeover.since[row] == 0
        due = (world.rounds_completed[1:] >= config.restart_every_rounds) if config.restart_every_rounds else due
        result = world.step(rates([p.act(obs, b) for b, p in enumerate(pilots)]))
        reached = [n + int(r) for n, r in zip(reached, result.target_reached[1:], strict=True)]
    return changes, reached, restarts, world


def test_the_followed_target_is_the_worlds_frame_by_frame():
    """Through both targets, a round each."""
    changes, reached, restarts, world = sail_and_follow(WORLD, 1400)
    assert world.rounds_completed.tolist() == [1, 1, 1]
    assert changes == reached == [2, 2] and restarts == [0, 0]


def test_the_followed_target_is_the_worlds_with_the_worlds_restarts():
    """Each robot is seen inside its last target in the frame of its round, and its leg from the start the
    World put it back at is measured anew in the next; robot2 reaches the east target again before the end."""
    changes, reached, restarts, world = sail_and_follow(WorldConfig(restart_every_rounds=1), 1400)
    assert world.rounds_completed.tolist() == [0, 0, 0] and world.target_index.tolist() == [0, 0, 1]
    assert changes == reached == [2, 3] and restarts == [1, 1]


# --- who is proposed, and when -----------------------------------------------------------------------------


def test_nobody_in_trouble_is_nobody_proposed():
    world = fresh_world()
    world.place_boat(1, -20.0, 0.0, EAST)
    world.place_boat(2, 20.0, 0.0, EAST)
    takeover = watching()
    assert takeover.propose(world.observe()) == NOBODY
    assert takeover.in_trouble(world.observe()).tolist() == [False, False]
    assert (takeover.in_control, takeover.held_frames, takeover.takeovers, takeover.frames_in_control) == (-1, 0, 0, 0)


def test_a_robot_in_trouble_is_proposed_and_counted_only_when_taken():
    world = fresh_world()
    world.place_boat(1, 95.0, 0.0, EAST)  # 5 m from the shore, heading at it
    world.place_boat(2, 0.0, 0.0, EAST)
    takeover = watching()
    obs = world.observe()
    assert takeover.in_trouble(obs).tolist() == [True, False]
    teacher = Autopilot(COURSE, WORLD, PILOT)  # aimed at the robot's followed target, the first
    assert takeover.propose(obs) == (1, teacher.act(obs, 1))
    assert (takeover.in_control, takeover.held_frames, takeover.takeovers, takeover.frames_in_control) == (1, 1, 0, 0)
    takeover.accepted(1, True)  # the first frame of the takeover taken: a takeover
    assert (takeover.takeovers, takeover.frames_in_control) == (1, 1)
    assert takeover.propose(obs) == (1, teacher.act(obs, 1))
    takeover.accepted(1, False)  # the frame before was taken too: the same takeover
    assert (takeover.held_frames, takeover.takeovers, takeover.frames_in_control) == (2, 1, 2)
    assert takeover.propose(obs)[0] == 1  # proposed, not taken: the hold goes on, nothing is counted
    assert (takeover.held_frames, takeover.takeovers, takeover.frames_in_control) == (3, 1, 2)
    assert takeover.propose(obs)[0] == 1
    takeover.accepted(1, True)  # taken again after a frame not taken: another takeover, in the same hold
    assert (takeover.in_control, takeover.held_frames, takeover.takeovers, takeover.frames_in_control) == (1, 4, 2, 3)


def test_a_hold_begun_in_frames_not_taken_is_counted_once_at_its_first_taken_frame():
    """robot1 proposed for 10 frames that are not taken (the teacher's boat sailing), then for 5 that are (it
    anchored): one takeover of 5 frames, in a hold of 15."""
    world = fresh_world()
    world.place_boat(1, 95.0, 0.0, EAST)
    world.place_boat(2, 0.0, 0.0, EAST)
    takeover = watching()
    obs = world.observe()
    for _ in range(10):
        assert takeover.propose(obs)[0] == 1
    assert (takeover.held_frames, takeover.takeovers, takeover.frames_in_control) == (10, 0, 0)
    take = Taking(takeover)
    for _ in range(5):
        assert take(obs)[0] == 1
    assert (takeover.in_control, takeover.held_frames, takeover.takeovers, takeover.frames_in_control) == \
        (1, 15, 1, 5)


def test_the_teachers_actions_are_an_autopilots_aimed_at_the_robots_target():
    """Sailed frame after frame, the robot proposed gets exactly the actions of an Autopilot of its own that sees
    the same observations, and the others keep their own choices."""
    world = fresh_world()
    world.place_boat(1, 92.0, 20.0, EAST, velocity_body_mps=(3.0, 0.0))
    world.place_boat(2, -20.0, 0.0, EAST)
    takeover = watching()
    take = Taking(takeover)
    teacher = Autopilot(COURSE, WORLD, PILOT)
    sailed = []
    for _ in range(150):  # within the hold: the teacher keeps the robot throughout
        obs = world.observe()
        expected = teacher.act(obs, 1)
        proposal = take(obs)
        assert proposal == (1, expected)
        actions = sail(world, (STRAIGHT, LEFT, RIGHT), proposal)
        assert actions[0] == STRAIGHT and actions[2] == RIGHT
        sailed.append(int(actions[1]))
    assert takeover.takeovers == 1 and takeover.frames_in_control == 150
    assert set(sailed) != {LEFT}  # the teacher's hands, not the robot's own choice
    assert teacher.state() == takeover.pilots[1].state()


def test_the_teacher_keeps_a_robot_exactly_hold_frames_once_it_is_out_of_trouble():
    world = fresh_world()
    world.place_boat(2, 0.0, 0.0, EAST)
    world.place_boat(1, 95.0, 0.0, EAST)
    takeover = watching()
    take = Taking(takeover)
    held = [take(world.observe())[0] == 1]
    world.place_boat(1, -20.0, 0.0, EAST)  # out of trouble from the next frame on
    for _ in range(250):
        boat, _ = take(world.observe())
        assert boat in (-1, 1)
        held.append(boat == 1)
    assert held == [True] * 200 + [False] * 51
    assert (takeover.in_control, takeover.takeovers, takeover.frames_in_control) == (-1, 1, 200)


def test_a_robot_still_in_trouble_is_kept_beyond_the_hold():
    world = fresh_world()
    world.place_boat(2, 0.0, 0.0, EAST)
    takeover = watching()
    take = Taking(takeover)
    for _ in range(260):
        world.place_boat(1, 95.0, 0.0, EAST)  # put back in trouble every frame
        assert take(world.observe())[0] == 1
    world.place_boat(1, -20.0, 0.0, EAST)
    assert take(world.observe()) == NOBODY
    assert (takeover.takeovers, takeover.frames_in_control, takeover.held_frames) == (1, 260, 260)


def test_one_robot_at_a_time_the_nearer_the_shore_first_then_the_other():
    world = fresh_world()
    world.place_boat(1, 95.0, 0.0, EAST)  # margin 5 - 8 = -3
    world.place_boat(2, 0.0, -36.0, SOUTH)  # margin 4 - 8 = -4: first
    takeover = watching()
    np.testing.assert_allclose(takeover.margins(world.observe()), [-3.0, -4.0], atol=1e-9)
    take = Taking(takeover)
    assert take(world.observe())[0] == 2
    world.place_boat(2, 0.0, 0.0, EAST)  # clear, while robot1 stays in trouble
    for _ in range(199):
        assert take(world.observe())[0] == 2
    # robot2 given back, robot1 taken in the same frame
    assert take(world.observe())[0] == 1
    assert (takeover.in_control, takeover.held_frames, takeover.takeovers, takeover.frames_in_control) == \
        (1, 1, 2, 201)


def test_the_boat_with_the_smaller_margin_is_taken_whatever_its_index():
    world = fresh_world()
    world.place_boat(1, 0.0, -37.0, SOUTH)  # margin 3 - 8 = -5: first
    world.place_boat(2, 95.0, 0.0, EAST)  # margin -3
    assert watching().propose(world.observe())[0] == 1


def test_the_supervision_sees_the_robots_poses_only():
    """The teacher's own boat, in trouble, is no robot; a robot in trouble is proposed anchored or not (whoever
    runs the schedule decides whether the proposal is taken)."""
    world = fresh_world()
    world.place_boat(0, 96.0, 0.0, EAST)
    world.place_boat(1, 95.0, 0.0, EAST)
    world.set_anchored(1, True)
    world.place_boat(2, 0.0, 0.0, EAST)
    obs = world.observe()
    assert watching().propose(obs)[0] == 1
    assert watching(robots=(2,)).propose(obs) == NOBODY


def test_a_sighting_is_all_the_supervision_needs():
    """Fed Sightings of the poses, velocities and wind alone, a Takeover proposes exactly what one fed the
    World's observations does, frame by frame, and ends in the same state."""
    world = fresh_world()
    world.place_boat(1, -30.0, -10.0, EAST)
    world.place_boat(2, 92.0, 20.0, EAST, velocity_body_mps=(3.0, 0.0))
    seen, sighted = watching(config=CIRCLING), watching(config=CIRCLING)
    take_seen, take_sighted = Taking(seen), Taking(sighted)
    proposed = set()
    for _ in range(700):
        obs = world.observe()
        proposal = take_seen(obs)
        assert take_sighted(Sighting(obs.pose, obs.velocity_body, obs.true_wind_map)) == proposal
        proposed.add(proposal[0])
        sail(world, (STRAIGHT, LEFT, STRAIGHT), proposal)
    assert proposed == {-1, 1, 2}
    assert sighted.state() == seen.state()


def test_a_takeover_needs_a_robot_to_watching():
    with pytest.raises(ValueError, match="at least one robot"):
        Takeover(COURSE, WORLD, [])


# --- the robot that makes no progress ----------------------------------------------------------------------


def circling_world() -> World:
    """robot1 turning left for ever mid-lake (its target the east one, which it drifts away from); robot2 at rest
    mid-lake, not watched."""
    world = fresh_world()
    world.place_boat(1, -30.0, -10.0, EAST)
    world.place_boat(2, 30.0, -10.0, EAST)
    world.set_anchored(2, True)
    return world


def sail_circling(world: World, takeover: Takeover, frames: int):
    """robot1 turning left until it is proposed (at most ``frames`` frames); beside it, the progress count of the
    module's docstring by hand (CIRCLING's 1 m): (frame proposed or None, frames without progress then, the
    proposal)."""
    aim = takeover.aims[0]
    mark, since = math.inf, 0
    proposal = NOBODY
    take = Taking(takeover)
    for frame in range(frames):
        obs = world.observe()
        d = math.hypot(obs.pose[1, 0] - aim[0], obs.pose[1, 1] - aim[1])
        mark, since = (d, 0) if d <= mark - 1.0 or mark == math.inf else (mark, since + 1)
        assert takeover.margins(obs)[0] > 0.0  # never near the shore: the trouble is the lack of progress
        proposal = take(obs)
        assert takeover.target.tolist() == [0]
        if proposal != NOBODY:
            return frame, since, proposal
        sail(world, (STRAIGHT, LEFT, STRAIGHT), proposal)
    return None, since, proposal


def test_a_robot_that_circles_is_taken_over_after_takeover_no_progress_s():
    world = circling_world()
    takeover = watching(robots=(1,), config=CIRCLING)
    np.testing.assert_allclose(takeover.aims[0], [70.0, -4.5], atol=1e-6)  # the east target's pole
    taken_at, since, proposal = sail_circling(world, takeover, 600)
    assert taken_at == 400 and since == 400 and proposal[0] == 1
    assert takeover.since[0] == 0 and takeover.mark_m[0] == math.inf  # the teacher sails its leg anew
    assert takeover.takeovers == 1
    assert takeover.pilots[1].target_index == 0


def test_a_robot_that_enters_its_target_counts_its_progress_on_the_new_leg():
    """robot1 held at rest mid-lake, no nearer its target frame after frame, put inside that target (the east one)
    at frame 300 and held there: its new leg (to the west target) counts from that frame, so it is astray 400
    frames later, not 100."""
    world = fresh_world()
    world.place_boat(1, 0.0, 0.0, EAST)
    world.set_anchored(1, True)
    takeover = watching(robots=(1,), config=CIRCLING)
    take = Taking(takeover)
    proposed = []
    for frame in range(800):
        if frame == 300:
            world.place_boat(1, *INSIDE_EAST, EAST)
        proposed.append(take(world.observe())[0])
        if frame in (299, 300):
            assert (takeover.target.tolist(), takeover.since.tolist()) == ([frame - 299], [299 * (frame == 299)])
        world.step(rates((STRAIGHT, STRAIGHT, STRAIGHT)))
    assert proposed.index(1) == 700 and set(proposed[:700]) == {-1}
    assert takeover.pilots[1].target_index == 1  # the teacher aims at the new target


def test_a_robot_that_sails_at_its_target_is_not_astray():
    world = fresh_world()
    world.place_boat(1, *INSIDE_EAST, WEST)
    config = replace(CIRCLING, takeover_no_progress_s=1.0)  # 1 m nearer every second
    takeover = watching(robots=(1,), config=config)
    assert takeover.no_progress_frames == 40
    assert takeover.propose(world.observe()) == NOBODY and takeover.target.tolist() == [1]  # on to the west target
    world.place_boat(1, -10.0, -4.5, WEST, velocity_body_mps=(3.0, 0.0))  # off the wind, at its pole
    start = world.observe().pose[1, 0]
    for _ in range(200):  # straight at the west target's pole, faster than 1 m a second
        assert takeover.propose(world.observe()) == NOBODY
        world.step(rates((STRAIGHT, STRAIGHT, STRAIGHT)))
    assert start - world.observe().pose[1, 0] > 20.0
    assert 0 <= takeover.since[0] < takeover.no_progress_frames and takeover.target.tolist() == [1]


@pytest.mark.parametrize("step_m, proposed_at", [(0.04, 400), (0.06, None)])
def test_a_robot_that_dawdles_is_astray(step_m, proposed_at):
    """Held mid-lake and moved ``step_m`` nearer the east target's pole each frame: 16 m in 10 s is less than the
    20 m of progress needed, so it is astray after 400 frames; 24 m in 10 s is progress every 334 frames."""
    world = fresh_world()
    world.set_anchored(1, True)
    takeover = watching(robots=(1,), config=replace(CIRCLING, takeover_progress_m=20.0))
    aim_x, aim_y = takeover.aims[0]
    proposed = None
    for frame in range(700):
        world.place_boat(1, -30.0 + step_m * frame, aim_y, EAST)
        if takeover.propose(world.observe()) != NOBODY:
            proposed = frame
            break
    assert proposed == proposed_at
    if proposed_at is None:
        assert takeover.mark_m[0] == pytest.approx(aim_x + 30.0 - step_m * 668, abs=1e-9)
        assert takeover.since[0] == 699 - 668


# --- state and restore -------------------------------------------------------------------------------------


def test_state_through_json_restores_into_a_fresh_takeover_with_identical_proposals():
    world = circling_world()
    world.set_anchored(2, False)
    world.place_boat(2, 95.0, 10.0, EAST, velocity_body_mps=(3.0, 0.0))  # heading for the east shore
    original = watching(config=CIRCLING)
    take_original = Taking(original)
    own = (STRAIGHT, LEFT, STRAIGHT)
    for _ in range(150):  # robot2 is taken at once and is in the middle of its hold
        obs = world.observe()
        sail(world, own, take_original(obs))
    assert original.in_control == 2 and original.held_frames == 150
    saved = json.loads(json.dumps(original.state()))
    assert set(saved) == STATE_KEYS and len(saved["target"]) == 2
    assert saved["last_xy"] == obs.pose[1:, :2].tolist()  # where the robots were at the last frame watched
    restored = watching(config=CIRCLING)
    restored.restore(saved)
    assert restored.state() == original.state()
    unrestored = watching(config=CIRCLING)
    # the boat taken the frame before is the trainer's (its ``taught``), not the takeover's
    take_restored, take_unrestored = Taking(restored, last=2), Taking(unrestored, last=2)
    differs = False
    boats_taken = set()
    for _ in range(700):
        obs = world.observe()
        proposal = take_original(obs)
        assert take_restored(obs) == proposal
        differs |= take_unrestored(obs) != proposal
        boats_taken.add(proposal[0])
        sail(world, own, proposal)
    assert restored.state() == original.state()
    assert original.takeovers >= 2 and boats_taken >= {1, 2}  # robot2 given back, then the astray robot1 taken
    assert differs  # what was restored decides the frames after it


def test_the_followed_target_is_part_of_the_state():
    """A Takeover whose state says robot1 is on for the west target measures robot1's leg to the west pole and
    hands the teacher that target; a fresh one (on for the east target) the east."""
    world = fresh_world()
    world.place_boat(1, 10.0, 0.0, EAST)
    world.place_boat(2, 0.0, 0.0, EAST)
    west, fresh = watching(), watching()
    state = west.state()
    assert state["target"] == [0, 0] and state["mark_m"] == [None, None] and state["since"] == [0, 0]
    assert state["last_xy"] == [None, None]
    west.restore({**state, "target": [1, 0]})
    obs = world.observe()
    assert west.propose(obs) == fresh.propose(obs) == NOBODY
    assert west.target.tolist() == [1, 0] and fresh.target.tolist() == [0, 0]
    assert west.mark_m[0] == math.hypot(10.0 + 70.0, 4.5) and fresh.mark_m[0] == math.hypot(10.0 - 70.0, 4.5)
    world.place_boat(1, 95.0, 0.0, EAST)
    obs = world.observe()
    assert west.propose(obs)[0] == fresh.propose(obs)[0] == 1
    assert (west.pilots[1].target_index, fresh.pilots[1].target_index) == (1, 0)


def test_the_last_position_is_part_of_the_state():
    """robot1 watched at rest mid-lake for 50 frames; a Takeover restored with its state goes on counting, one
    restored with robot1's last position 6 m off (or with none) measures robot1's progress anew (or, knowing no
    position before, goes on counting: no jump is seen)."""
    world = fresh_world()
    world.place_boat(1, -30.0, -10.0, EAST)
    world.set_anchored(1, True)
    original = watching(robots=(1,), config=CIRCLING)
    for _ in range(50):
        assert original.propose(world.observe()) == NOBODY
    state = json.loads(json.dumps(original.state()))
    assert (state["since"], state["last_xy"]) == ([49], [[-30.0, -10.0]])
    restored, moved, forgotten = (watching(robots=(1,), config=CIRCLING) for _ in range(3))
    restored.restore(state)
    moved.restore({**state, "last_xy": [[-24.0, -10.0]]})
    forgotten.restore({**state, "last_xy": [None]})
    assert np.isnan(forgotten.last_xy).all()
    obs = world.observe()
    mark = math.hypot(-30.0 - original.aims[0, 0], -10.0 - original.aims[0, 1])
    for takeover, since in ((original, 50), (restored, 50), (moved, 0), (forgotten, 50)):
        assert takeover.propose(obs) == NOBODY
        assert (takeover.since.tolist(), takeover.mark_m.tolist(), takeover.last_xy.tolist()) == \
            ([since], [mark], [[-30.0, -10.0]])


# --- a robot the world puts elsewhere -----------------------------------------------------------------------


def test_a_robot_put_elsewhere_is_measured_anew_in_that_frame():
    """robot1 held at rest mid-lake (CIRCLING's 1 m of progress, reset_jump_m 5 m): moved 4 m farther from its
    aim at frame 100 it is no nearer (the count goes on); put 30 m away at frame 200 its progress is measured
    anew from there in that very frame; astray 400 frames after that, not after the first frame."""
    assert CIRCLING.reset_jump_m == 5.0
    world = fresh_world()
    world.set_anchored(1, True)
    world.place_boat(1, 0.0, 0.0, EAST)
    world.place_boat(2, 30.0, -10.0, EAST)
    takeover = watching(robots=(1,), config=CIRCLING)
    aim = takeover.aims[0]
    proposed = []
    for frame in range(700):
        if frame == 100:
            world.place_boat(1, -4.0, 0.0, EAST)
        if frame == 200:
            world.place_boat(1, -34.0, 0.0, EAST)
        proposed.append(takeover.propose(world.observe())[0])
        if frame in (99, 100, 199):
            assert (takeover.since.tolist(), takeover.mark_m.tolist()) == ([frame], [math.hypot(-aim[0], -aim[1])])
        if frame in (200, 201):
            assert (takeover.since.tolist(), takeover.mark_m.tolist()) == \
                ([frame - 200], [math.hypot(-34.0 - aim[0], -aim[1])])
        world.step(rates((STRAIGHT, STRAIGHT, STRAIGHT)))
    assert proposed.index(1) == 600 and set(proposed[:600]) == {-1}


def test_a_robot_the_shore_sends_back_to_its_start_is_measured_anew_in_that_frame():
    """With contact_resets_to_start: robot1 sailing east 3 m/s from 2 m short of the east shore (the shore's
    margin off: no need to keep off it), away from its aim, touches the shore and is put back at its start; the
    supervision measures its leg anew from the start in the frame it is seen there."""
    config = replace(WORLD, contact_resets_to_start=True)
    world = fresh_world(config)
    world.place_boat(1, 98.0, 0.0, EAST, velocity_body_mps=(3.0, 0.0))
    world.place_boat(2, 30.0, -10.0, EAST)
    world.set_anchored(2, True)
    takeover = Takeover(COURSE, config, (1,), replace(CIRCLING, takeover_min_distance_m=0.0))
    aim = takeover.aims[0]
    for frame in range(100):
        assert takeover.propose(world.observe()) == NOBODY
        assert takeover.target.tolist() == [0] and takeover.since.tolist() == [frame]
        if world.step(rates((STRAIGHT, STRAIGHT, STRAIGHT))).boundary_contact[1]:
            break
    assert 0 < frame < 99
    obs = world.observe()
    start = world.start_poses[1]
    assert obs.pose[1].tolist() == start.tolist()
    assert takeover.propose(obs) == NOBODY
    assert (takeover.target.tolist(), takeover.since.tolist(), takeover.mark_m.tolist()) == \
        ([0], [0], [math.hypot(start[0] - aim[0], start[1] - aim[1])])
