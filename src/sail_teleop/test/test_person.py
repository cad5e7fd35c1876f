"""The person at the keyboard (sail_teleop.core.person), pure: exact seeding, reaction times, minimum hold, wrong and
late presses, keys through teleop_node's KeyState, and the PersonTeacher sailing the default course."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from sail_sim.core import World, WorldConfig, default_course
from sail_teleop.core import KeyState, PersonConfig, PersonModel, PersonTeacher
from sail_teleop.core.autopilot import LEFT, RIGHT, STRAIGHT
from sail_teleop.core.evaluation import Sail
from sail_teleop.core.person import ACTION_OF_TURN
from scipy.stats import binom

QUIET = {"repeat_delay_s": 100.0}  # no auto-repeats: the keys typed are the decisions alone
KEY = {LEFT: "left", RIGHT: "right", STRAIGHT: "space"}


def typed_after_changes(model: PersonModel, n: int, done, period_ms: int = 3500, max_ms: int = 3000) -> list:
    """Change the wanted action every ``period_ms`` (left, straight, right, straight, ...) and step the model
    every millisecond after each change until ``done(typed, wanted)``; per change (wanted, [(ms after, key)])."""
    assert model.step(-1.0, STRAIGHT) == ["space"]  # the hand on the keys at the first frame
    out = []
    for i in range(n):
        wanted = (LEFT, STRAIGHT, RIGHT, STRAIGHT)[i % 4]
        typed = []
        for k in range(max_ms):
            typed += [(k, key) for key in model.step((i * period_ms + k) / 1000.0, wanted)]
            if done(typed, wanted):
                break
        out.append((wanted, typed))
    return out


def first_key_typed(typed, _wanted) -> bool:
    return bool(typed)


def right_key_typed(typed, wanted) -> bool:
    return any(key == KEY[wanted] for _, key in typed)


@pytest.mark.parametrize("field, value, match", [
    ("reaction_mean_s", 0.0, "reaction_mean_s must be > 0"), ("reaction_std_s", -0.1, "reaction_std_s"),
    ("reaction_min_s", 0.3, "must not exceed reaction_mean_s"), ("min_hold_s", math.nan, "min_hold_s"),
    ("repeat_interval_s", 0.0, "repeat_interval_s must be > 0"), ("wrong_press_fraction", 1.5, r"in \[0, 1\]"),
    ("late_press_fraction", -0.1, "late_press_fraction"), ("late_extra_s", math.inf, "late_extra_s"),
    ("seed", -1, "seed"), ("seed", 1.5, "seed"), ("repeat_delay_s", True, "repeat_delay_s")])
def test_bad_values_are_refused(field, value, match):
    with pytest.raises(ValueError, match=match):
        PersonConfig(**{field: value})


def test_exact_seeding_same_seed_same_keys():
    rng = np.random.default_rng(5)
    wanted = np.repeat(rng.integers(0, 3, 400), rng.integers(1, 60, 400))  # runs of 1 to 59 frames

    def keys(seed: int) -> list:
        model = PersonModel(PersonConfig(seed=seed, wrong_press_fraction=0.1, late_press_fraction=0.1))
        return [tuple(model.step(k / 40.0, int(w))) for k, w in enumerate(wanted)]

    first = keys(3)
    assert first == keys(3)
    assert first != keys(4)
    assert sum(map(len, first)) > 1000


def test_reaction_times_match_the_config():
    """2,000 changes of the wanted action, seen 3.5 s apart, stepped every ms: the time from each change to its key
    has the configured mean (0.25 s) and standard deviation (0.08 s) within 0.01 s (about four standard errors
    of each, plus the millisecond steps), and never undercuts the floor."""
    config = PersonConfig(wrong_press_fraction=0.0, late_press_fraction=0.0, **QUIET)
    model = PersonModel(config)
    changes = typed_after_changes(model, 2000, first_key_typed)
    delays_s = np.array([typed[0][0] / 1000.0 for _, typed in changes])
    assert [typed[0][1] for _, typed in changes] == [KEY[wanted] for wanted, _ in changes]
    print(f"\n[person] reaction times over {len(delays_s)} decisions: mean {delays_s.mean():.4f} s, std "
          f"{delays_s.std():.4f} s, min {delays_s.min():.3f} s, max {delays_s.max():.3f} s")
    assert delays_s.mean() == pytest.approx(config.reaction_mean_s, abs=0.01)
    assert delays_s.std() == pytest.approx(config.reaction_std_s, abs=0.01)
    assert delays_s.min() >= config.reaction_min_s
    assert model.decisions == 2000 and model.wrong_presses == model.late_presses == 0


def test_wrong_and_late_presses_in_their_shares():
    """A wrong press is the opposite turn key, then the right one a reaction later; a late one comes
    late_extra_s (1 s here) later: counted from the keys, each share is inside its 99.9% binomial interval."""
    config = PersonConfig(wrong_press_fraction=0.2, late_press_fraction=0.15, late_extra_s=1.0, seed=11, **QUIET)
    model = PersonModel(config)
    changes = typed_after_changes(model, 2000, right_key_typed)
    turns = [(w, typed) for w, typed in changes if w != STRAIGHT]
    wrong = [typed for w, typed in turns if typed[0][1] != KEY[w]]
    late = sum(typed[0][0] > 750 for _, typed in changes)  # a prompt reaction above 0.75 s: p < 1e-4
    for count, n, p in ((len(wrong), len(turns), config.wrong_press_fraction),
                        (late, len(changes), config.late_press_fraction)):
        low, high = binom.interval(0.999, n, p)
        assert low <= count <= high, (count, n, p)
    assert (model.wrong_presses, model.late_presses) == (len(wrong), late)
    for typed in wrong:  # the wrong key, then the right one no sooner than a reaction later
        (t_wrong, _), (t_right, right) = typed
        assert right in ("left", "right") and t_right - t_wrong >= 1000.0 * config.reaction_min_s - 1
    assert all(len(typed) == 1 for w, typed in changes if w == STRAIGHT or typed[0][1] == KEY[w])
    print(f"\n[person] wrong presses {len(wrong)} of {len(turns)} turns, late {late} of {len(changes)} decisions")


def test_a_turn_key_is_held_at_least_the_minimum_hold():
    """Turns wanted for 1 ms to 0.3 s: each key goes down for at least min_hold_s (0.1 s, to the ms), and the
    shortest are held exactly that long."""
    config = PersonConfig(wrong_press_fraction=0.0, late_press_fraction=0.0, **QUIET)
    model = PersonModel(config)
    rng = np.random.default_rng(2)
    model.step(-1.0, STRAIGHT)
    holds_ms = []
    for i in range(300):
        turn_ms = int(rng.integers(1, 300))
        wanted = LEFT if i % 2 else RIGHT
        typed = []
        for k in range(2000):
            typed += [(k, key) for key in model.step(i * 2.0 + k / 1000.0, wanted if k < turn_ms else STRAIGHT)]
        assert [key for _, key in typed] == [KEY[wanted], "space"]
        holds_ms.append(typed[1][0] - typed[0][0])
    assert min(holds_ms) >= 1000.0 * config.min_hold_s - 1
    assert sum(h <= 101 for h in holds_ms) > 20


def frames_of_runs(seed: int, n_runs: int, shortest: int) -> list[int]:
    """A wanted action per frame: runs of shortest..120 frames, each another action than the one before."""
    rng = np.random.default_rng(seed)
    wanted, action = [], STRAIGHT
    for _ in range(n_runs):
        action = (action + int(rng.integers(1, 3))) % 3
        wanted += [action] * int(rng.integers(shortest, 121))
    return wanted


@pytest.mark.parametrize("repeat_delay_s, repeat_interval_s", [(0.5, 0.03), (0.25, 0.04), (0.0, 0.05)])
def test_the_keys_through_key_state_give_the_wanted_actions(repeat_delay_s, repeat_interval_s):
    """With one reaction time (0.2625 s: 10.5 frames at 40 frames/s) and no mistakes, teleop_node's KeyState fed
    the keys holds exactly the wanted actions 11 frames later: auto-repeats keep a long turn (longer than the
    0.7 s a first press holds), the stop key ends every turn on time."""
    config = PersonConfig(reaction_mean_s=0.2625, reaction_std_s=0.0, wrong_press_fraction=0.0,
                          late_press_fraction=0.0, repeat_delay_s=repeat_delay_s, repeat_interval_s=repeat_interval_s)
    model, keys = PersonModel(config), KeyState(math.radians(40.0))
    wanted = frames_of_runs(1, 150, shortest=5)  # at least 5 frames: longer than the minimum hold
    applied, typed_keys = [], 0
    for k, w in enumerate(wanted):
        typed = model.step(k / 40.0, w)
        typed_keys += len(typed)
        for key in typed:
            keys.press(key, k / 40.0)
        applied.append(ACTION_OF_TURN[keys.held(k / 40.0)])
    assert applied[11:] == wanted[:-11]
    assert applied[:11] == [STRAIGHT] * 11
    assert model.decisions == 150 and typed_keys > 2 * model.decisions  # the auto-repeats came
    assert max(len(run) for run in _runs(wanted) if run[0] != STRAIGHT) > 0.7 * 40  # a turn longer than a press


def _runs(values):
    start = 0
    for i in range(1, len(values) + 1):
        if i == len(values) or values[i] != values[start]:
            yield values[start:i]
            start = i


def test_a_clock_that_runs_back_lets_go():
    model = PersonModel(PersonConfig(reaction_std_s=0.0, wrong_press_fraction=0.0, late_press_fraction=0.0))
    assert model.step(10.0, LEFT) == ["space"] and model.step(10.3, LEFT) == ["left"]  # the hand on the keys first
    model.step(10.31, STRAIGHT)  # a stop decided, due 0.25 s later
    assert model.step(0.0, STRAIGHT) == ["space"] and model.held == STRAIGHT  # a restarted sim: nothing held or
    # pending, the hand on the keys again
    assert model.step(1.0, STRAIGHT) == []
    assert model.step(1.1, RIGHT) == [] and model.step(1.4, RIGHT) == ["right"]
    with pytest.raises(ValueError, match="wanted action"):
        model.step(2.0, 3)
    with pytest.raises(ValueError, match="now_s must be finite"):
        model.step(math.nan, STRAIGHT)


def sail_frames(teacher: PersonTeacher, world: World, n: int) -> list:
    """Sail n frames; per frame the observation the teacher saw (copies), its action and its keys."""
    out, cmd = [], np.zeros(1)
    for _ in range(n):
        obs = world.observe()
        seen = (obs.pose[0].copy(), obs.velocity_body[0].copy(), obs.true_wind_map.copy())
        action = teacher.act(*seen)
        out.append((seen, action, tuple(teacher.last_keys)))
        cmd[0] = teacher.yaw_rates_radps[action]
        world.step(cmd)
    return out


def test_the_teacher_is_seeded_exactly_and_resumes_from_its_state():
    course, world_config = default_course(), WorldConfig()

    def teacher(seed: int) -> PersonTeacher:
        return PersonTeacher(course, world_config, person=PersonConfig(seed=seed, wrong_press_fraction=0.1))

    runs = {seed: sail_frames(teacher(seed), World(world_config, course, ("teacher",)), 3000) for seed in (1, 1, 2)}
    again = sail_frames(teacher(1), World(world_config, course, ("teacher",)), 3000)
    assert [(a, k) for _, a, k in again] == [(a, k) for _, a, k in runs[1]]
    assert [a for _, a, _ in runs[2]] != [a for _, a, _ in runs[1]]
    first, world = teacher(1), World(world_config, course, ("teacher",))
    sail_frames(first, world, 1500)
    state = json.loads(json.dumps(first.state()))
    later = sail_frames(first, world, 1500)
    resumed = teacher(7)
    resumed.restore(state)
    assert [(resumed.act(*seen), tuple(resumed.last_keys)) for seen, _, _ in later] == [(a, k) for _, a, k in later]
    assert resumed.state() == first.state()


def test_the_teacher_mirrors_the_autopilots_interface():
    course, world_config = default_course(), WorldConfig(frame_rate_hz=20.0)
    teacher = PersonTeacher(course, world_config)
    world = World(world_config, course, ("teacher",))
    obs = world.observe()
    assert teacher.act(obs, 0) in (LEFT, STRAIGHT, RIGHT) and teacher.frame == 1 and teacher.now_s() == 0.05
    assert teacher.yaw_rates_radps.tolist() == pytest.approx([math.radians(20.0), 0.0, -math.radians(20.0)])
    assert (teacher.target_index, teacher.side) == (teacher.autopilot.target_index, teacher.autopilot.side)
    assert teacher.course is teacher.autopilot.course and teacher.world_config == world_config
    teacher.reset()
    assert teacher.frame == 0 and teacher.person.decisions == 0 and teacher.keys.held(0.0) == 0


class Counting:
    """A teacher whose turning frames are counted (Sail reads the rest through it)."""

    def __init__(self, teacher):
        self.teacher, self.frames, self.turning = teacher, 0, 0

    def __getattr__(self, name):
        return getattr(self.teacher, name)

    def act(self, obs, boat) -> int:
        action = self.teacher.act(obs, boat)
        self.frames, self.turning = self.frames + 1, self.turning + (action != STRAIGHT)
        return action


def test_the_person_teacher_sails_five_rounds_from_each_start_of_the_default_course(capsys):
    """From each of the default course's three starts, 5 rounds with the default person (seed 0)."""
    course, world_config = default_course(), WorldConfig()
    person_rounds, pilot_rounds, decisions, wrong, late, stalls, mismatches = [], [], 0, 0, 0, 0, 0
    turning = {"person": [0, 0], "autopilot": [0, 0]}  # frames turning, frames
    for start in course.starts:
        teacher = PersonTeacher(course, world_config)
        world = World(world_config, course, ("teacher",))
        world.place_boat(0, *start)
        counted = Counting(teacher)
        sail = Sail(world, counted).run(rounds=5, max_frames=5 * 4000)
        turning["person"] = [turning["person"][0] + counted.turning, turning["person"][1] + counted.frames]
        person_rounds += sail.rounds
        stalls, mismatches = stalls + sail.stalls, mismatches + sail.target_mismatches
        decisions, wrong, late = decisions + teacher.person.decisions, wrong + teacher.person.wrong_presses, \
            late + teacher.person.late_presses
        pilot = Sail.start(course, world_config, tuple(start))
        pilot.pilot = counted = Counting(pilot.pilot)
        pilot.run(rounds=5, max_frames=5 * 4000)
        pilot_rounds += pilot.rounds
        turning["autopilot"] = [turning["autopilot"][0] + counted.turning, turning["autopilot"][1] + counted.frames]
    steps = np.array([f for f, _ in person_rounds], dtype=float)
    pilot_steps = np.array([f for f, _ in pilot_rounds], dtype=float)
    clean = sum(c == 0 for _, c in person_rounds)
    contacts = sum(c for _, c in person_rounds)
    with capsys.disabled():
        print(f"\n[person] default course, 5 rounds from each of its 3 starts: {len(person_rounds)} rounds, {clean} "
              f"without boundary contact ({contacts} contacts, {stalls} stalls); steps per round {steps.mean():.1f} "
              f"+- {steps.std():.1f} (the autopilot alone from the same starts: {pilot_steps.mean():.1f} +- "
              f"{pilot_steps.std():.1f}, {sum(c == 0 for _, c in pilot_rounds)} clean); {decisions} decisions "
              f"({decisions / steps.sum() * 40.0:.2f} a second), {wrong} wrong and {late} late presses; turning "
              f"{turning['person'][0] / turning['person'][1]:.0%} of the frames (the autopilot alone "
              f"{turning['autopilot'][0] / turning['autopilot'][1]:.0%})")
    assert len(person_rounds) == 15
    assert clean >= 13 and stalls <= 1 and mismatches == 0
    assert steps.mean() < 1.3 * pilot_steps.mean()
    assert wrong > 0 and late > 0
