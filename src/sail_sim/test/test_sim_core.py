"""The world's physics, referee and course handling, on the ROS-free core."""

from dataclasses import replace
import math

import numpy as np
import pytest
from sail_sim.core import Course, CourseError, World, WorldConfig, default_course, steady_state_polar

DEG = math.pi / 180.0
CFG = WorldConfig()
RATE = CFG.frame_rate_hz
# A plain rectangle 200 x 100 m with a target near each end, the wind (from 22.5 deg) as by default.
BOX = [(0.0, 0.0), (200.0, 0.0), (200.0, 100.0), (0.0, 100.0)]
EAST = [(150.0, 40.0), (170.0, 40.0), (170.0, 60.0), (150.0, 60.0)]
WEST = [(30.0, 40.0), (50.0, 40.0), (50.0, 60.0), (30.0, 60.0)]


def box_world(config=CFG, n=1, **kw):
    course = Course(boundary=BOX, targets=(EAST, WEST), starts=[(100.0, 50.0, -67.5 * DEG)] * n)
    return World(config, course, boat_names=[f"b{i}" for i in range(n)], **kw)


def wind_from_rad(world):
    w = world.true_wind_map
    return math.atan2(-w[1], -w[0])


# --- physics -------------------------------------------------------------------------------


def test_polar_is_zero_head_to_wind_fastest_across_and_slower_dead_downwind():
    angles = np.deg2rad(np.arange(0.0, 181.0, 5.0))
    speeds = steady_state_polar(CFG, angles)
    across = speeds[np.argmin(abs(angles - math.pi / 2))]
    assert speeds[0] < 1e-6 * across
    assert 60.0 <= math.degrees(angles[np.argmax(speeds)]) <= 120.0
    assert speeds[-1] < 0.8 * across
    assert np.all(speeds[1:] > 0.0)
    assert np.allclose(steady_state_polar(CFG, -angles), speeds)


def test_polar_matches_the_world_sailing_a_straight_line():
    world = box_world()
    off_wind = 90.0 * DEG
    world.place_boat(0, 20.0, 5.0, wind_from_rad(world) + off_wind)  # heads north-north-west... across
    world.place_boat(0, 100.0, 50.0, wind_from_rad(world) - off_wind)
    speed = 0.0
    for _ in range(int(3 * RATE)):
        world.step(np.zeros(1))
        speed = float(np.hypot(*world.observe().velocity_body[0]))
    assert speed == pytest.approx(float(steady_state_polar(CFG, np.array([off_wind]))[0]), rel=0.02)


def test_drag_integration_is_stable_at_the_frame_rate():
    # Still air, moving straight ahead: the apparent wind is dead ahead, the sail gives nothing and
    # only drag acts; the semi-implicit update then matches u(t) = u0 / (1 + k u0 t) at every frame.
    still = replace(CFG, true_wind_speed_mps=0.0)
    world = box_world(still)
    u0 = 40.0
    world.place_boat(0, 20.0, 50.0, 0.0, velocity_body_mps=(u0, 0.0))
    k_surge = still.surge_drag_coeff_n_per_mps2 / still.boat_mass_kg
    for n in range(1, 41):
        world.step(np.zeros(1))
        u, v = world.observe().velocity_body[0]
        assert v == 0.0
        assert u == pytest.approx(u0 / (1 + k_surge * u0 * n * still.dt_s), rel=1e-12)
    # Sideways: dt k v0 = 1.5, where explicit Euler would overshoot through zero; here it decays.
    world.place_boat(0, 100.0, 50.0, 0.0, velocity_body_mps=(0.0, 15.0))
    assert still.dt_s * still.sway_drag_coeff_n_per_mps2 / still.boat_mass_kg * 15.0 > 1.0
    sway = []
    for _ in range(40):
        world.step(np.zeros(1))
        sway.append(world.observe().velocity_body[0, 1])
    assert np.all(np.array(sway) > 0) and np.all(np.diff(sway) < 0)


@pytest.mark.parametrize("cmd_deg_per_frame, expected",
                         [(0.3, 0.3), (1.0, 1.0), (5.0, 1.0), (-7.0, -1.0), (-0.5, -0.5)])
def test_heading_changes_by_exactly_the_clamped_command(cmd_deg_per_frame, expected):
    world = box_world()
    yaw0 = world.observe().pose[0, 2]
    result = []
    for k in range(1, 31):
        world.step(np.array([cmd_deg_per_frame * DEG * RATE]))
        obs = world.observe()
        delta = math.remainder(obs.pose[0, 2] - yaw0, 2 * math.pi)
        result.append(abs(delta - k * expected * DEG))
        assert obs.applied_yaw_rate_radps[0] == pytest.approx(expected * DEG * RATE, abs=1e-12)
    assert max(result) < 1e-12


def test_non_finite_command_is_refused_and_changes_nothing():
    world = box_world(n=2)
    before = world.observe()
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match="not finite"):
            world.step(np.array([0.0, bad]))
    after = world.observe()
    assert after.frame == before.frame and np.array_equal(after.pose, before.pose)
    with pytest.raises(ValueError, match="expected 2"):
        world.step(np.zeros(3))


# --- referee -------------------------------------------------------------------------------


def run_until(world, predicate, cmd, max_frames=4000):
    for _ in range(max_frames):
        result = world.step(cmd)
        if predicate(result):
            return result
    raise AssertionError("condition never met")


def test_a_normal_frame_gives_minus_one():
    world = box_world(n=3)
    result = world.step(np.zeros(3))
    assert result.reward.tolist() == [-1.0, -1.0, -1.0]
    assert not (result.target_reached | result.round_complete | result.boundary_contact | result.stall).any()


def test_boundary_contact_zeroes_velocity_and_counts_once_per_contact():
    far_targets = ([(10.0, 10.0), (30.0, 10.0), (30.0, 30.0), (10.0, 30.0)],
                   [(10.0, 70.0), (30.0, 70.0), (30.0, 90.0), (10.0, 90.0)])
    world = World(CFG, Course(boundary=BOX, targets=far_targets, starts=[(100.0, 50.0, 0.0)]), ["b0"])
    world.place_boat(0, 190.0, 20.0, 0.0, velocity_body_mps=(8.0, 0.0))  # heading east at a wall 10 m off
    rewards = []
    contacts = []
    for _ in range(200):  # keep driving into the wall
        r = world.step(np.zeros(1))
        rewards.append(r.reward[0])
        contacts.append(r.boundary_contact[0])
        if r.boundary_contact[0]:
            obs = world.observe()
            assert np.array_equal(obs.velocity_body[0], [0.0, 0.0])
    assert sum(contacts) == 1 and rewards.count(-10000.0) == 1
    obs = world.observe()
    assert world.course.inside_area(obs.pose[:, :2])[0]
    assert 0.0 < 200.0 - obs.pose[0, 0] < 0.1
    # Turn away (touching again while still at the wall does not count), get clear, come back.
    turn = CFG.max_yaw_rate_radps
    for k in range(180 + 120):  # left, through the wind, to the west: leeway takes it off the wall
        r = world.step(np.array([turn if k < 180 else 0.0]))
        assert not r.boundary_contact[0]
    assert world.course.distance_to_boundary(world.observe().pose[:, :2])[0] > CFG.contact_rearm_distance_m
    for _ in range(180):
        world.step(np.array([-turn]))
    r = run_until(world, lambda r: r.reward[0] not in (-1.0, -2000.0), np.zeros(1))
    assert r.boundary_contact[0] and r.reward[0] == -10000.0


def test_contact_can_reset_the_boat_to_its_start():
    world = box_world(replace(CFG, contact_resets_to_start=True))
    world.place_boat(0, 195.0, 20.0, 0.0, velocity_body_mps=(8.0, 0.0))
    r = run_until(world, lambda r: r.boundary_contact[0], np.zeros(1), 100)
    assert r.reward[0] == -10000.0
    obs = world.observe()
    assert np.array_equal(obs.pose[0], world.start_poses[0]) and np.array_equal(obs.velocity_body[0], [0, 0])


def test_entering_the_target_gives_1000_switches_target_and_completes_rounds():
    world = box_world()
    assert world.observe().target_index[0] == 0
    world.place_boat(0, 149.0, 50.0, 0.0, velocity_body_mps=(6.0, 0.0))
    r = run_until(world, lambda r: r.reward[0] != -1.0, np.zeros(1), 40)
    assert r.target_reached[0] and not r.round_complete[0] and r.reward[0] == 1000.0
    obs = world.observe()
    assert obs.target_index[0] == 1 and world.course.inside_target(0, obs.pose[:, :2])[0]
    assert world.step(np.zeros(1)).reward[0] == -1.0  # still inside east, but west is current now
    world.place_boat(0, 51.0, 50.0, math.pi, velocity_body_mps=(6.0, 0.0))
    r = run_until(world, lambda r: r.reward[0] != -1.0, np.zeros(1), 40)
    assert r.target_reached[0] and r.round_complete[0] and r.reward[0] == 1000.0
    assert world.observe().target_index[0] == 0 and world.rounds_completed[0] == 1
    assert r.events(0) == ["target_reached", "round_complete"]


def test_inside_target_is_the_referees_test():
    world = box_world()
    rng = np.random.default_rng(3)
    for _ in range(300):
        x, y = rng.uniform([140, 30], [180, 70])
        world.reset_boats(np.ones(1, bool))
        world.place_boat(0, float(x), float(y), wind_from_rad(world) + math.pi / 2)  # no stall
        predicted = world.course.inside_target(0, [(x, y)])[0]
        r = world.step(np.zeros(1))  # a boat at rest barely moves in one frame
        moved = world.observe().pose[0, :2]
        assert r.target_reached[0] == world.course.inside_target(0, moved[None])[0]
        if abs(x - 150) > 0.1 and abs(x - 170) > 0.1 and abs(y - 40) > 0.1 and abs(y - 60) > 0.1:
            assert r.target_reached[0] == predicted


def test_stall_after_heading_into_the_dead_zone_counts_once_and_rearms():
    world = box_world()
    world.place_boat(0, 100.0, 50.0, wind_from_rad(world), velocity_body_mps=(3.0, 0.0))
    r = run_until(world, lambda r: r.reward[0] != -1.0, np.zeros(1))
    assert r.stall[0] and r.reward[0] == -2000.0
    assert np.hypot(*world.observe().velocity_body[0]) < CFG.stall_speed_mps
    for _ in range(100):  # still stalled: no second penalty
        assert world.step(np.zeros(1)).reward[0] == -1.0
    # Bear away out of the dead zone (out of the stall), then head up again: a new stall counts.
    world.place_boat(0, 100.0, 50.0, wind_from_rad(world) + 60 * DEG)
    world.step(np.zeros(1))
    world.place_boat(0, 100.0, 50.0, wind_from_rad(world), velocity_body_mps=(0.5, 0.0))
    assert world.step(np.zeros(1)).stall[0]


def test_no_stall_outside_the_dead_zone_even_at_rest():
    world = box_world()
    world.place_boat(0, 100.0, 50.0, wind_from_rad(world) + CFG.dead_zone_half_angle_deg * DEG + 0.05)
    assert world.step(np.zeros(1)).reward[0] == -1.0


def test_precedence_boundary_over_stall_over_target():
    # boundary > stall: moving slowly head to wind into the wall.
    world = box_world()
    wind_from = wind_from_rad(world)
    x = 200.0 - 0.01 / math.cos(wind_from)  # 1 cm short of the east wall along the heading
    world.place_boat(0, x, 50.0, wind_from, velocity_body_mps=(0.9, 0.0))
    r = world.step(np.zeros(1))
    assert r.boundary_contact[0] and not r.stall[0] and r.reward[0] == -10000.0
    assert world.step(np.zeros(1)).reward[0] == -1.0  # the coinciding stall was suppressed, not deferred
    # stall > target: drifting slowly head to wind into the east target; the target counts next frame.
    world = box_world()
    course = world.course
    world.place_boat(0, 149.99, 50.0, 0.0, velocity_body_mps=(0.0, 0.0))
    # place the boat heading into the wind, with a slow drift that crosses the target edge this frame
    world.place_boat(0, 150.0 - 0.005, 50.0, wind_from, velocity_body_mps=(0.5, 0.0))
    r = world.step(np.zeros(1))
    assert course.inside_target(0, world.observe().pose[:, :2])[0]
    assert r.stall[0] and not r.target_reached[0] and r.reward[0] == -2000.0
    r = world.step(np.zeros(1))
    assert r.target_reached[0] and r.reward[0] == 1000.0


# --- boats, anchoring, reset, determinism ----------------------------------------------------


def test_anchored_boats_hold_get_zero_and_no_events_but_are_observed():
    world = World(boat_names=["teacher", "robot1", "robot2"])
    for _ in range(80):
        world.step(np.zeros(3))
    world.set_anchored("teacher", True)
    held = world.observe()
    for _ in range(200):
        r = world.step(np.array([1.0, 1.0, 1.0]))
        assert r.reward[0] == 0.0 and not r.events(0)
    obs = world.observe()
    assert np.array_equal(obs.pose[0], held.pose[0]) and np.array_equal(obs.velocity_body[0], [0, 0])
    assert obs.applied_yaw_rate_radps[0] == 0.0 and obs.anchored.tolist() == [True, False, False]
    assert np.isfinite(obs.boundary_ranges[0]).all() and np.linalg.norm(obs.apparent_wind_body[0]) > 0
    assert not np.array_equal(obs.pose[1], held.pose[1])
    world.set_anchored(0, False)
    world.step(np.zeros(3))
    assert world.observe().velocity_body[0, 0] > 0.0


def test_reset_boats_and_reset():
    world = World()
    for _ in range(100):
        world.step(np.array([0.5, -0.5, 0.2]))
    world.set_anchored(2, True)
    world.reset_boats(np.array([True, False, True]))
    obs = world.observe()
    assert np.array_equal(obs.pose[[0, 2]], world.start_poses[[0, 2]])
    assert not np.array_equal(obs.pose[1], world.start_poses[1])
    assert obs.frame == 100 and obs.anchored.tolist() == [False, False, True]
    world.reset()
    obs = world.observe()
    assert obs.frame == 0 and np.array_equal(obs.pose, world.start_poses) and not obs.anchored.any()


def test_starts_are_apart_clear_and_across_the_wind():
    world = World()
    obs = world.observe()
    xy = obs.pose[:, :2]
    assert min(np.linalg.norm(xy[i] - xy[j]) for i in range(3) for j in range(i)) > 10.0
    assert (world.course.distance_to_boundary(xy) >= 20.0).all()
    off = np.abs(np.remainder(obs.pose[:, 2] - wind_from_rad(world) + math.pi, 2 * math.pi) - math.pi)
    assert np.allclose(off, math.pi / 2)


def trajectory(seed, config):
    world = World(config, seed=seed)
    rng = np.random.default_rng(99)
    rows = []
    for _ in range(600):
        r = world.step(rng.uniform(-1, 1, 3))
        obs = world.observe()
        rows.append(np.concatenate([obs.pose.ravel(), obs.velocity_body.ravel(), obs.true_wind_map,
                                    obs.target_ranges.ravel(), r.reward]))
    return np.array(rows)


def test_same_seed_same_commands_same_trajectory_bit_for_bit():
    gusty = replace(CFG, wind_shift_std_deg=10.0, wind_gust_std_fraction=0.2)
    a, b = trajectory(5, gusty), trajectory(5, gusty)
    assert a.tobytes() == b.tobytes()
    assert a.tobytes() != trajectory(6, gusty).tobytes()
    world = World(gusty, seed=5)
    first = [world.step(np.zeros(3)) for _ in range(5)]
    world.reset()
    again = [world.step(np.zeros(3)) for _ in range(5)]
    assert all(np.array_equal(x.reward, y.reward) for x, y in zip(first, again, strict=True))
    # No variation by default: the wind is constant and the generator untouched.
    assert np.array_equal(World().true_wind_map, CFG.true_wind_map())


def test_default_wind_blows_from_east_north_east():
    w = CFG.true_wind_map()
    assert math.degrees(math.atan2(-w[1], -w[0])) == pytest.approx(22.5)
    assert np.linalg.norm(w) == pytest.approx(CFG.true_wind_speed_mps)


def test_the_kernels_read_the_config_by_name():
    physics = replace(CFG, contact_resets_to_start=True, reward_stall=-7.0).physics()
    assert physics.shape == (1,) and not physics.flags.writeable
    record = physics[0]
    assert record["dt_s"] == 1.0 / RATE and record["max_yaw_rate_radps"] == CFG.max_yaw_rate_radps
    assert record["dead_zone_half_angle_rad"] == math.radians(CFG.dead_zone_half_angle_deg)
    assert bool(record["contact_resets_to_start"]) and record["reward_stall"] == -7.0
    assert record["reward_target"] == CFG.reward_target and record["reward_step"] == CFG.reward_step


def test_config_refuses_nonsense():
    with pytest.raises(ValueError, match="boat_mass_kg"):
        WorldConfig(boat_mass_kg=0.0)
    with pytest.raises(ValueError, match="finite"):
        WorldConfig(true_wind_speed_mps=math.nan)
    with pytest.raises(ValueError, match="unique"):
        World(boat_names=["a", "a"])


# --- course --------------------------------------------------------------------------------


def test_default_course_validates_and_round_trips_through_yaml(tmp_path):
    from pathlib import Path

    course = default_course().validate()
    shipped = Path(__file__).resolve().parents[1] / "config" / "course_default.yaml"
    loaded = Course.from_yaml(shipped)
    assert np.array_equal(loaded.boundary, course.boundary) and loaded.target_names == ("east", "west")
    assert np.allclose(loaded.starts, course.starts, atol=1e-12)
    import yaml

    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(course.to_dict()))
    assert np.allclose(Course.from_yaml(path).starts, course.starts)


def course_dict(**changes):
    data = default_course().to_dict()
    data.update(changes)
    return data


@pytest.mark.parametrize("changes, message", [
    ({"boundary": [[0, 0], [10, 0]]}, "at least 3"),
    ({"boundary": [[-100, -40], [100, 40], [100, -40], [-100, 30]]}, "intersect"),
    ({"boundary": [[0, 0], [1, 1], [2, 2]]}, "no area"),
    ({"targets": {"east": [[60, -15], [80, -15], [80, 15], [60, 15]]}}, "at least two"),
    ({"targets": {"east": [[90, -15], [120, -15], [120, 15], [90, 15]],
                  "west": [[-80, -15], [-60, -15], [-60, 15], [-80, 15]]}}, "outside the navigable area"),
    ({"targets": {"east": [[60, 20], [80, 20], [80, 45], [60, 45]],
                  "west": [[-80, -15], [-60, -15], [-60, 15], [-80, 15]]}}, "target 0 \\(east\\)"),
    ({"targets": {"east": [[-15, 25], [15, 25], [15, 36], [-15, 36]],
                  "west": [[-80, -15], [-60, -15], [-60, 15], [-80, 15]]}}, "crosses or touches boundary"),
    ({"starts": [[0, 10, 0], [150, 0, 0]]}, "start 1 .* outside"),
    ({"starts": [[0, -39, 0]]}, "from the boundary"),
    ({"starts": [[70, 0, 0]]}, "inside target 0"),
    ({"starts": [[0, 0]]}, "starts"),
    ({"boundary": "square"}, "boundary"),
])
def test_course_validation_names_the_problem(changes, message):
    with pytest.raises(CourseError, match=message):
        Course.from_dict(course_dict(**changes))


def test_course_yaml_errors_name_the_file(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("boundary: [[0, 0], [1, 0], [1, 1]]\ntargets: {}\n")
    with pytest.raises(CourseError, match="bad.yaml: missing starts"):
        Course.from_yaml(path)
    with pytest.raises(CourseError, match="cannot read"):
        Course.from_yaml(tmp_path / "absent.yaml")


@pytest.mark.parametrize("angle_deg", [22.5, 90.0, 137.0, 180.0, -67.5])
def test_a_turned_course_still_validates(angle_deg):
    """The default area has two collinear north-shore edges; turned, rounding must not make them cross."""
    course = default_course()
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    rot = np.array([[c, -s], [s, c]])
    starts = course.starts.copy()
    starts[:, :2] = starts[:, :2] @ rot.T
    Course(boundary=course.boundary @ rot.T, targets=tuple(t @ rot.T for t in course.targets),
           starts=starts, target_names=course.target_names).validate()


def test_the_world_description_keeps_the_courses_target_order():
    from sail_common.world import WorldDescription
    from sail_sim.core import describe, world_of

    course = default_course()
    reversed_course = Course(boundary=course.boundary, targets=tuple(reversed(course.targets)),
                             starts=course.starts, target_names=tuple(reversed(course.target_names))).validate()
    assert reversed_course.target_names[0] > reversed_course.target_names[1]  # not in alphabetical order
    text = describe(WorldConfig(), reversed_course, ("teacher",)).to_json()
    _, received = world_of(WorldDescription.from_json(text))
    assert received.target_names == reversed_course.target_names
    for got, sent in zip(received.targets, reversed_course.targets, strict=True):
        np.testing.assert_array_equal(got, sent)
