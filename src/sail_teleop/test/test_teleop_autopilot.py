"""The scripted teacher on sail_sim's World: round success and steps per round, tacking, boundary, API."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from sail_sim.core import Course, World, WorldConfig, default_course
from sail_teleop.core import Autopilot, AutopilotConfig
from sail_teleop.core.evaluation import Sail, random_start, round_figures

PAPER_HUMAN_STEPS = (1424.8, 36.1)


def test_round_success_and_steps_per_round_on_the_default_course(capsys):
    """>= 50 rounds from 25 seeded random starts: >= 95% without boundary contact; steps per round printed."""
    world_config = WorldConfig()
    f = round_figures(default_course(), world_config, n_starts=25, rounds_per_start=2, seed=0)
    with capsys.disabled():
        print(f"\n[autopilot] default course, {f.rounds} rounds from 25 seeded starts: {f.clean_fraction:.0%} "
              f"without boundary contact; steps per round {f.steps_mean:.1f} +- {f.steps_std:.1f} (first round "
              f"from the start {f.first_steps_mean:.1f} +- {f.first_steps_std:.1f}, full target-to-target rounds "
              f"{f.full_steps_mean:.1f} +- {f.full_steps_std:.1f}); paper's human {PAPER_HUMAN_STEPS[0]} +- "
              f"{PAPER_HUMAN_STEPS[1]}")
    assert f.incomplete == 0 and f.rounds == 50
    assert f.clean_fraction >= 0.95, f"only {f.clean_fraction:.0%} of rounds without boundary contact"
    assert f.stalls == 0  # it never sails into the dead zone and stops there
    assert f.target_mismatches == 0  # its own target tracking agrees with the referee
    assert 500 < f.steps_mean < 4000  # a sane figure, whatever the tuning


def test_actions_and_headings_on_a_seeded_start():
    world_config = WorldConfig()
    course = default_course()
    sail = Sail.start(course, world_config, random_start(course, world_config, np.random.default_rng(7)))
    sail.run(rounds=2, max_frames=8000)
    assert len(sail.rounds) == 2
    assert sail.actions == {0, 1, 2}  # only the paper's three actions, and all of them
    assert min(sail.desired_off_wind_deg) >= world_config.dead_zone_half_angle_deg + 8.0  # never aims into it


def test_wind_shifts_and_gusts_from_seeds():
    """Seeded wind variation: the teacher reads the wind it observes and still sails clean rounds."""
    course = default_course()
    rounds = []
    for seed in range(6):
        world_config = WorldConfig(seed=seed, wind_shift_std_deg=5.0, wind_gust_std_fraction=0.1)
        start = random_start(course, world_config, np.random.default_rng(100 + seed))
        sail = Sail.start(course, world_config, start).run(rounds=2, max_frames=9000)
        assert len(sail.rounds) == 2
        rounds += sail.rounds
    assert sum(contacts == 0 for _, contacts in rounds) >= len(rounds) - 1


def rotated(course: Course, angle_deg: float) -> Course:
    """The course turned about the origin: with the wind fixed, the legs meet it at other angles."""
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    rot = np.array([[c, -s], [s, c]])
    starts = course.starts.copy()
    starts[:, :2] = starts[:, :2] @ rot.T  # the start headings stay across the wind
    return Course(boundary=course.boundary @ rot.T, targets=tuple(t @ rot.T for t in course.targets),
                  starts=starts, target_names=course.target_names).validate()


@pytest.mark.parametrize("angle_deg", [22.5, 90.0, 180.0, -67.5])
def test_any_valid_course(angle_deg):
    """Dead upwind and dead downwind legs (22.5), legs across the wind (90, -67.5), mirrored (180)."""
    course = rotated(default_course(), angle_deg)
    sail = Sail.start(course, WorldConfig()).run(rounds=2, max_frames=9000)
    assert len(sail.rounds) == 2, f"{len(sail.rounds)} rounds in {sail.frames} frames"
    assert all(contacts == 0 for _, contacts in sail.rounds)
    assert sail.stalls == 0 and sail.target_mismatches == 0


def test_three_targets_round_a_concave_shore():
    """A spit of land from the north shore down to the middle lies between targets a and b: the teacher
    rounds it by the corner waypoint and sails every leg. Known limit: leaving b, tucked in the
    north-west corner, for c in the south, it touches the shore once a round (its turn model is too
    cautious to tack out of the corner at full speed, so it goes round the long way)."""
    boundary = [(-60, -60), (60, -60), (60, 60), (10, 60), (0, 0), (-10, 60), (-60, 60)]
    targets = (
        [(25, 15), (40, 15), (40, 30), (25, 30)],
        [(-40, 15), (-25, 15), (-25, 30), (-40, 30)],
        [(-8, -45), (8, -45), (8, -33), (-8, -33)],
    )
    course = Course(boundary=boundary, targets=targets, starts=[(0.0, -10.0, 0.0)],
                    target_names=("a", "b", "c")).validate()
    pilot = Autopilot(course)
    assert pilot.waypoints == pytest.approx(np.array([[0.0, -15.0]]))  # 15 m inside the spit's tip
    sail = Sail.start(course, WorldConfig())
    contacts_by_leg = {}
    while len(sail.rounds) < 2 and sail.frames < 12000:
        leg = int(sail.world.target_index[0])
        before = sail.contacts
        sail.run(rounds=len(sail.rounds) + 1, max_frames=1)
        contacts_by_leg[leg] = contacts_by_leg.get(leg, 0) + sail.contacts - before
    assert len(sail.rounds) == 2
    assert contacts_by_leg[1] == 0  # a -> b, round the spit
    assert contacts_by_leg[0] == 0
    assert contacts_by_leg[2] <= 2


def test_tacks_to_a_target_straight_upwind():
    """The east target dead upwind: the teacher must zig-zag, changing tack at least once, never aiming at it."""
    course = rotated(default_course(), 22.5)
    sail = Sail.start(course, WorldConfig())
    sides = []
    while not sail.world.target_index[0]:  # until it reaches the first target
        sail.run(rounds=1, max_frames=1)
        sides.append(sail.pilot.side)
        assert sail.frames < 4000
    assert len(set(sides)) == 2
    assert min(sail.desired_off_wind_deg) >= 30.0 + 8.0  # dead zone + the default margin


def test_turns_away_from_the_shore_at_speed():
    """Fast toward the north shore, 25 m off: the lookahead turns it away in time."""
    sail = Sail.start(default_course(), WorldConfig())
    sail.world.place_boat(0, -50.0, 15.0, math.radians(90.0), (12.0, 0.0))
    sail.run(rounds=1, max_frames=600)
    assert sail.contacts == 0


def test_leaves_the_shore_after_a_contact():
    """Stopped against the west shore where, from rest, the side force pushes it back onto the shore:
    it finds a heading that sails it clear, then completes a round."""
    sail = Sail.start(default_course(), WorldConfig(), (-99.95, 13.7, math.radians(-38.0)))
    sail.run(rounds=1, max_frames=6000)
    assert len(sail.rounds) == 1


def test_both_call_forms_agree_and_pickle_keeps_the_state():
    course = default_course()
    world = World(WorldConfig(), course, ("teacher",))
    a, b = Autopilot(course, world.config), Autopilot(course, world.config)
    for _ in range(300):
        obs = world.observe()
        action = a.act(obs, 0)
        assert b.act(obs.pose[0], obs.velocity_body[0], obs.true_wind_map) == action
        world.step(np.array([a.yaw_rates_radps[action]]))
    c = pickle.loads(pickle.dumps(a))
    for _ in range(300):
        obs = world.observe()
        action = a.act(obs, 0)
        assert c.act(obs, 0) == action
        world.step(np.array([a.yaw_rates_radps[action]]))
    assert c.target_index == a.target_index and c.side == a.side


def test_target_tracking_and_reset():
    course = default_course()
    pilot = Autopilot(course)
    wind = WorldConfig().true_wind_map()
    pilot.act(np.array([0.0, 10.0, 0.0]), np.zeros(2), wind)
    assert pilot.target_index == 0
    for x in np.linspace(0.0, 70.0, 36):  # sail there in 2 m steps
        pilot.act(np.array([x, 10.0 - x / 7.0, 0.0]), np.zeros(2), wind)
        assert pilot.target_index == (1 if x >= 60.0 else 0)  # x >= 60: inside the east target
    pilot.act(np.array([0.0, 10.0, 0.0]), np.zeros(2), wind)  # a 70 m jump: the sim reset the boat
    assert pilot.target_index == 0
    pilot.act(np.array([70.0, 0.0, 0.0]), np.zeros(2), wind)  # jumps reset; being inside then advances
    assert pilot.target_index == 1
    pilot.reset()
    assert pilot.target_index == 0
    # With contacts resetting boats to their start, a jump is a contact: the target stays.
    keeps = Autopilot(course, WorldConfig(contact_resets_to_start=True))
    keeps.act(np.array([70.0, 0.0, 0.0]), np.zeros(2), wind)
    keeps.act(np.array([0.0, 10.0, 0.0]), np.zeros(2), wind)
    assert keeps.target_index == 1


def test_yaw_rates_and_config_checks():
    pilot = Autopilot(default_course())
    assert pilot.yaw_rates_radps == pytest.approx([math.radians(40.0), 0.0, -math.radians(40.0)])
    with pytest.raises(ValueError, match="lookahead_s"):
        AutopilotConfig(lookahead_s=-1.0)
    with pytest.raises(ValueError, match="sweep_step_deg"):
        Autopilot(default_course(), config=AutopilotConfig(sweep_step_deg=0.0))
    with pytest.raises(ValueError, match="no heading"):
        Autopilot(default_course(), WorldConfig(dead_zone_half_angle_deg=175.0))
