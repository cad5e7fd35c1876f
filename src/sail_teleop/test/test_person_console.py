"""The person at the console (pure): on sail_sim's World, the keys it types go through teleop_node's key model
(``Steering`` + ``KeyState``) back into the boats' commands. In ANCHOR a robot heading for the shore is selected
with ``1`` a reaction time after the supervision proposes it, steered with the arrow and stop keys, and given back
with ``0`` a reaction time after the proposal ends; outside ANCHOR no selection key, and the keys are exactly the
teacher's PersonModel's."""

from __future__ import annotations

import math

import numpy as np
from sail_sim.core import World, WorldConfig, default_course
from sail_teleop.core import Autopilot, AutopilotConfig, PersonConfig, PersonModel
from sail_teleop.core.autopilot import STRAIGHT
from sail_teleop.core.console_person import SELECTION_STREAM, TEACHER, ConsolePerson
from sail_teleop.core.keys import KeyState
from sail_teleop.core.steering import Steering
from sail_teleop.core.takeover import Takeover

WORLD, COURSE = WorldConfig(), default_course()
RATE = WORLD.frame_rate_hz
PILOT = AutopilotConfig(takeover_hold_s=2.0, takeover_no_progress_s=1000.0)  # only the shore counts
PERSON = PersonConfig(seed=3)
SELECTION_KEYS = {"0", "1", "2"}


class Teleop:
    """teleop_node's key model: keys in, each boat's yaw rate out (the teacher's, and the selected robot's)."""

    def __init__(self):
        self.steering = Steering(["robot1", "robot2"])
        self.keys = KeyState(WORLD.max_yaw_rate_radps)

    def press(self, keys: list[str], now_s: float) -> None:
        for key in keys:
            if self.steering.selects(key):
                if self.steering.select(key):
                    self.keys.release()
            elif self.keys.press(key, now_s):
                self.steering.start()

    def commands(self, now_s: float) -> np.ndarray:
        held = self.keys.command(now_s)
        teacher = self.steering.teacher_yaw_rate(held)
        robots = [rate if in_control else 0.0 for in_control, rate in self.steering.takeover_values(held)]
        return np.array([0.0 if teacher is None else teacher, *robots])


def shore_world() -> World:
    """The teacher's boat and robot2 anchored; robot1 12 m from the east shore, heading for it at 2 m/s."""
    world = World(WORLD, COURSE)
    world.set_anchored(0, True)
    world.set_anchored(2, True)
    world.place_boat(1, 88.0, 0.0, 0.0, velocity_body_mps=(2.0, 0.0))
    return world


def sail(world: World, person: ConsolePerson, frames: int, anchored: bool, teacher: Autopilot | None = None):
    """``frames`` frames of the person at the console; per frame (keys, proposal, pending selection, when the
    selected boat's hands were ready before the frame)."""
    teleop, log = Teleop(), []
    for k in range(frames):
        now_s = k / RATE
        obs = world.observe()
        wanted = STRAIGHT if teacher is None else teacher.act(obs, 0)
        ready_s = person.hands[person.selected].ready_s
        keys = person.step(now_s, wanted, anchored, obs)
        log.append((keys, person.proposal, person.pending, ready_s))
        teleop.press(keys, now_s)
        world.step(teleop.commands(now_s))
    return log


def first_frame_at(due_s: float) -> int:
    """The first frame whose time is ``due_s`` or later."""
    k = math.floor(due_s * RATE)
    return k if k / RATE >= due_s else k + 1


def test_a_robot_heading_for_the_shore_is_selected_steered_and_given_back_at_reaction_times():
    world = shore_world()
    person = ConsolePerson(PersonModel(PERSON), Takeover(COURSE, WORLD, [1, 2], PILOT))
    log = sail(world, person, 500, anchored=True)
    proposed = [k for k, (_, (boat, _), *_) in enumerate(log) if boat == 1]
    typed = [(k, key) for k, (keys, *_) in enumerate(log) for key in keys]
    selections = [(k, key) for k, key in typed if key in SELECTION_KEYS]
    begun, ended = proposed[0], proposed[-1] + 1
    assert proposed == list(range(begun, ended)) and all(boat == -1 for _, (boat, _), *_ in log[ended:])
    assert [key for _, key in selections] == ["1", "0"]
    # each selection a reaction time (the selection generator's draws, floored; none late here) after it was seen
    rng = np.random.Generator(np.random.PCG64([PERSON.seed, SELECTION_STREAM]))
    mu, sigma = PERSON.lognormal()
    reactions = []
    for _ in range(2):
        delay_s, late_u = rng.lognormal(mu, sigma), rng.random()
        assert late_u >= PERSON.late_press_fraction
        reactions.append(max(float(delay_s), PERSON.reaction_min_s))
    assert log[begun][2] == (max(begun / RATE + reactions[0], log[begun][3]), 1)
    assert selections[0][0] == first_frame_at(log[begun][2][0])
    # the give-back a reaction later, or once the robot's last key pending then is pressed
    assert log[ended][2] == (max(ended / RATE + reactions[1], log[ended][3]), TEACHER)
    due_s = log[ended][2][0]
    assert selections[1][0] == first_frame_at(due_s)
    # the keys: the hand on the keys, the robot's selection, its turns, its return; only arrows and stops between
    keys = [key for _, key in typed]
    first, back = keys.index("1"), keys.index("0")
    assert keys[:first] == ["space"] and keys[first + 1] == "space" and keys[back + 1:] == ["space"]
    assert set(keys[first + 1:back]) <= {"left", "right", "space"} and {"left", "right"} & set(keys[first + 1:back])
    assert person.selections == 2 and person.selected == TEACHER


def test_the_robot_sailed_by_those_keys_is_clear_of_the_shore():
    world = shore_world()
    person = ConsolePerson(PersonModel(PERSON), Takeover(COURSE, WORLD, [1, 2], PILOT))
    sail(world, person, 500, anchored=True)
    assert world.observe().pose[1, 0] < 88.0  # turned back from the east shore (x = 100)


def test_outside_anchor_no_selection_key_and_the_teachers_keys_alone():
    """The same frames, robot1 heading for the shore and proposed, but not in ANCHOR: the keys are a bare
    PersonModel's fed the teacher's Autopilot, frame by frame."""
    world = shore_world()
    world.set_anchored(0, False)
    person = ConsolePerson(PersonModel(PERSON), Takeover(COURSE, WORLD, [1, 2], PILOT))
    log = sail(world, person, 800, anchored=False, teacher=Autopilot(COURSE, WORLD, PILOT))
    assert any(boat == 1 for _, (boat, _), *_ in log)
    typed = [keys for keys, *_ in log]
    assert not SELECTION_KEYS & {key for keys in typed for key in keys}
    replay_world = shore_world()
    replay_world.set_anchored(0, False)
    bare, teacher, teleop, expected = PersonModel(PERSON), Autopilot(COURSE, WORLD, PILOT), Teleop(), []
    for k in range(800):
        now_s = k / RATE
        expected.append(bare.step(now_s, teacher.act(replay_world.observe(), 0)))
        teleop.press(expected[-1], now_s)
        replay_world.step(teleop.commands(now_s))
    assert typed == expected and sum(map(len, typed)) > 50


def test_without_robots_the_keys_are_the_teachers_person_model():
    person, bare = ConsolePerson(PersonModel(PERSON)), PersonModel(PERSON)
    wanted = [0] * 30 + [1] * 20 + [2] * 40 + [1] * 30
    for k, action in enumerate(wanted):
        assert person.step(k / RATE, action, anchored=True) == bare.step(k / RATE, action)
    assert person.person.state() == bare.state()


def test_the_same_seed_types_the_same_keys():
    logs = []
    for _ in range(2):
        person = ConsolePerson(PersonModel(PERSON), Takeover(COURSE, WORLD, [1, 2], PILOT))
        logs.append([keys for keys, *_ in sail(shore_world(), person, 400, anchored=True)])
    assert logs[0] == logs[1]
