"""A person at the keyboard, free of ROS: the scripted teacher's decisions pressed as keys by a human's hands.

``PersonModel`` is fed, frame by frame, the sim time and the action the scripted teacher wants, and answers
with the key names a person would type at that time: it sees each change of the wanted action and carries it
out a reaction time later (drawn from a lognormal, floored), sometimes later still (a late press) or with the
opposite turn key first (a wrong press, corrected after another reaction time); it holds a turn key at least
``min_hold_s``, sends the keyboard's auto-repeats while it holds it (after ``repeat_delay_s``, every
``repeat_interval_s``), and ends a turn with the stop key. A person does one thing at a time: a decision is
carried out no sooner than the one before it. At the first frame it sees, the person puts a hand on the keys
and types the stop key (it turns nothing; a teleop_node that waits for the teacher's first key starts).

``PersonTeacher`` is the headless teacher with a person's hands, called as ``Autopilot``: ``Autopilot`` ->
``PersonModel`` -> ``KeyState`` (teleop_node's key-hold model), so the action applied to the teacher's boat
is what teleop_node would command from those keys. Its time is the frame count over the frame rate.
Everything is deterministic from ``PersonConfig.seed``.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, fields
import math
from typing import NamedTuple

import numpy as np
from sail_sim.core import Course, WorldConfig

from sail_teleop.core.autopilot import LEFT, RIGHT, STRAIGHT, Autopilot, AutopilotConfig
from sail_teleop.core.keys import CCW, CW, HOLD_TIMEOUT_S, NO_TURN, REPEAT_TIMEOUT_S, KeyBindings, KeyState

ACTIONS = (LEFT, STRAIGHT, RIGHT)
OPPOSITE = {LEFT: RIGHT, RIGHT: LEFT}
ACTION_OF_TURN = {CCW: LEFT, NO_TURN: STRAIGHT, CW: RIGHT}  # KeyState.held -> the action it commands


@dataclass(frozen=True)
class PersonConfig:
    """How a person's hands carry out the teacher's decisions (times in s of sim time)."""

    reaction_mean_s: float = 0.25  # from seeing a change of the wanted action to the key: lognormal mean...
    reaction_std_s: float = 0.08  # ...and standard deviation...
    reaction_min_s: float = 0.1  # ...never quicker than this
    min_hold_s: float = 0.1  # a turn key stays down at least this long
    repeat_delay_s: float = 0.5  # a held key's first auto-repeat comes this long after the press (GNOME: 500 ms)...
    repeat_interval_s: float = 0.03  # ...then one every this long (GNOME: 30 ms; the web console: 50 ms)
    wrong_press_fraction: float = 0.02  # share of turn decisions pressed with the opposite turn key first
    late_press_fraction: float = 0.05  # share of decisions carried out late_extra_s later still
    late_extra_s: float = 0.4
    seed: int = 0  # of the person's generator (PCG64)

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "seed":
                if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                    raise ValueError(f"PersonConfig.seed must be an integer >= 0, got {value!r}")
            elif isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) \
                    or value < 0.0:
                raise ValueError(f"PersonConfig.{f.name} must be finite and >= 0, got {value!r}")
        if self.reaction_mean_s <= 0.0:
            raise ValueError(f"PersonConfig.reaction_mean_s must be > 0, got {self.reaction_mean_s}")
        if self.reaction_min_s > self.reaction_mean_s:
            raise ValueError(f"PersonConfig.reaction_min_s ({self.reaction_min_s}) must not exceed reaction_mean_s "
                             f"({self.reaction_mean_s})")
        if self.repeat_interval_s <= 0.0:
            raise ValueError(f"PersonConfig.repeat_interval_s must be > 0, got {self.repeat_interval_s}")
        for name in ("wrong_press_fraction", "late_press_fraction"):
            if getattr(self, name) > 1.0:
                raise ValueError(f"PersonConfig.{name} must be in [0, 1], got {getattr(self, name)}")

    def lognormal(self) -> tuple[float, float]:
        """(mu, sigma) of the log of the reaction time: a lognormal of mean ``reaction_mean_s`` and standard
        deviation ``reaction_std_s`` (before the floor)."""
        sigma2 = math.log1p((self.reaction_std_s / self.reaction_mean_s) ** 2)
        return math.log(self.reaction_mean_s) - 0.5 * sigma2, math.sqrt(sigma2)


class Reaction(NamedTuple):
    """One decision of the person: a change of the wanted action seen at ``seen_s``, carried out at ``due_s``
    (or later, to honour the minimum hold of the key down)."""

    seq: int  # decisions made before it
    seen_s: float
    due_s: float
    action: int  # the wanted action (LEFT, STRAIGHT, RIGHT)
    wrong: bool  # pressed with the opposite turn key first, corrected at ``corrected_s``
    late: bool  # late_extra_s added to its reaction time
    corrected_s: float  # nan unless wrong


def _finite_or_none(value: float):
    return value if math.isfinite(value) else None


def _float_or(value, default: float) -> float:
    return default if value is None else float(value)


class PersonModel:
    """A person pressing keys to carry out the wanted actions (the module docstring says how).

    ``step(now_s, wanted)`` once per frame, time not decreasing (a clock that runs backwards, a restarted
    sim, makes the person let go of everything and start afresh, generator kept), returns the key names typed
    by ``now_s``: the bindings' first left, right and stop key (default ``left``, ``right``, ``space``), the
    stop key first at the first frame.
    Every decision draws exactly four numbers from the generator, whatever comes of it.
    """

    def __init__(self, config: PersonConfig | None = None, bindings: KeyBindings | None = None):
        self.config = config or PersonConfig()
        bindings = bindings or KeyBindings()
        self.key_of = {LEFT: bindings.left_keys[0], RIGHT: bindings.right_keys[0]}
        self.stop_key = bindings.stop_keys[0]
        self._mu, self._sigma = self.config.lognormal()
        self.reset()

    def reset(self) -> None:
        """As new: nothing held, nothing pending, the generator at its seed, no decisions counted."""
        self.rng = np.random.Generator(np.random.PCG64(self.config.seed))
        self.decisions = self.wrong_presses = self.late_presses = 0
        self.last: Reaction | None = None  # the newest decision
        self._let_go()

    def let_go(self) -> None:
        """Let go of every key and forget what is pending (the generator and the counts kept): the next ``step``
        types the stop key first, as at the first frame. For a person whose keys now steer another boat."""
        self._let_go()

    def _let_go(self) -> None:
        self.now_s = -math.inf
        self.wanted = STRAIGHT  # the wanted action last seen
        self.held = STRAIGHT  # the turn key held down: LEFT, RIGHT, or STRAIGHT for none
        self.pressed_s = -math.inf  # when the held key went down
        self.next_repeat_s = math.inf
        self.ready_s = -math.inf  # the newest decision's due time: the next comes no sooner
        self.done_seq = -1  # the newest decision carried out
        self._pending: list[tuple[float, int, int, bool]] = []  # (due_s, seq, action, wrong), by due time

    def step(self, now_s: float, wanted: int) -> list[str]:
        """See the wanted action at ``now_s`` (s); return the keys typed by then, in order."""
        if wanted not in ACTIONS:
            raise ValueError(f"wanted action must be one of {ACTIONS}, got {wanted!r}")
        if not math.isfinite(now_s):
            raise ValueError(f"now_s must be finite, got {now_s}")
        if now_s < self.now_s:
            self._let_go()
        keys = [self.stop_key] if self.now_s == -math.inf else []  # the first frame: the hand on the keys
        self.now_s = now_s
        if wanted != self.wanted:
            self.wanted = wanted
            self._decide(now_s, wanted)
        while True:
            decision_s = self._pending[0][0] if self._pending else math.inf
            if self.held != STRAIGHT:
                decision_s = max(decision_s, self.pressed_s + self.config.min_hold_s)
            if min(decision_s, self.next_repeat_s) > now_s:
                return keys
            if self.next_repeat_s <= decision_s:
                keys.append(self.key_of[self.held])
                self.next_repeat_s += self.config.repeat_interval_s
            else:
                keys.extend(self._carry_out(decision_s, *self._pending.pop(0)))

    def _decide(self, now_s: float, wanted: int) -> None:
        """A change of the wanted action seen: when and how the person will carry it out."""
        c = self.config
        delay_s, late_u, wrong_u, correction_s = self.rng.lognormal(self._mu, self._sigma), self.rng.random(), \
            self.rng.random(), self.rng.lognormal(self._mu, self._sigma)
        late = bool(late_u < c.late_press_fraction)
        wrong = bool(wanted != STRAIGHT and wrong_u < c.wrong_press_fraction)
        due_s = max(now_s + max(float(delay_s), c.reaction_min_s) + (c.late_extra_s if late else 0.0), self.ready_s)
        self.ready_s = due_s
        corrected_s = due_s + max(float(correction_s), c.reaction_min_s) if wrong else math.nan
        self.last = Reaction(self.decisions, now_s, due_s, wanted, wrong, late, corrected_s)
        bisect.insort(self._pending, (due_s, self.decisions, wanted, wrong))
        if wrong:  # the person sees the boat turn the wrong way and presses the right key
            bisect.insort(self._pending, (corrected_s, self.decisions, wanted, False))
        self.decisions += 1
        self.wrong_presses += wrong
        self.late_presses += late

    def _carry_out(self, at_s: float, _due_s: float, seq: int, action: int, wrong: bool) -> list[str]:
        """Carry out a decision at ``at_s``: press a turn key, or the stop key to end a turn."""
        if seq < self.done_seq:
            return []  # a correction overtaken by a newer decision
        self.done_seq = seq
        if wrong:
            action = OPPOSITE[action]
        if action == self.held:
            return []
        self.held = action
        if action == STRAIGHT:
            self.next_repeat_s = math.inf
            return [self.stop_key]
        self.pressed_s = at_s
        self.next_repeat_s = at_s + self.config.repeat_delay_s
        return [self.key_of[action]]

    def state(self) -> dict:
        """What the person remembers between frames, as JSON values (``restore`` takes them back)."""
        return {"rng": self.rng.bit_generator.state, "counts": [self.decisions, self.wrong_presses, self.late_presses],
                "now_s": _finite_or_none(self.now_s), "wanted": self.wanted, "held": self.held,
                "pressed_s": _finite_or_none(self.pressed_s), "next_repeat_s": _finite_or_none(self.next_repeat_s),
                "ready_s": _finite_or_none(self.ready_s), "done_seq": self.done_seq,
                "pending": [list(p) for p in self._pending]}

    def restore(self, state: dict) -> None:
        """Undo ``state()`` (the caller has checked the values); ``last`` is not kept."""
        self.rng.bit_generator.state = state["rng"]
        self.decisions, self.wrong_presses, self.late_presses = (int(n) for n in state["counts"])
        self.now_s = _float_or(state["now_s"], -math.inf)
        self.wanted, self.held = int(state["wanted"]), int(state["held"])
        self.pressed_s = _float_or(state["pressed_s"], -math.inf)
        self.next_repeat_s = _float_or(state["next_repeat_s"], math.inf)
        self.ready_s = _float_or(state["ready_s"], -math.inf)
        self.done_seq = int(state["done_seq"])
        self._pending = [(float(t), int(s), int(a), bool(w)) for t, s, a, w in state["pending"]]
        self.last = None


class PersonTeacher:
    """The scripted teacher sailing through a person's keys: ``Autopilot`` -> ``PersonModel`` -> ``KeyState``.

    Called as ``Autopilot`` (``act(obs, boat)`` or ``act(pose, velocity_body, true_wind_map)``, once per frame;
    ``reset``, ``state``, ``restore``; ``target_index`` (settable), ``aim_points``, ``side``,
    ``desired_heading_rad``, ``yaw_rates_radps``, ``course``, ``world_config``, ``config``). ``act`` returns
    the action the keys hold at this frame's time, ``frame / frame_rate_hz`` (frame counted from 0 by its calls),
    as teleop_node would command it; ``wanted`` is the Autopilot's action of the frame and ``last_keys`` the keys
    typed at it. ``hold_timeout_s`` and ``repeat_timeout_s`` are teleop_node's parameters of the same names;
    ``person`` is the ``PersonModel`` (``person.config`` its ``PersonConfig``), ``keys`` the ``KeyState``,
    ``autopilot`` the ``Autopilot``.

    ``state()`` is not the Autopilot's: it holds the Autopilot's (under ``"autopilot"``), the person's, the keys'
    and the frame count. The batched trainer's ``act_runs`` reads an Autopilot's arrays directly and has no
    person: this teacher is stepped one frame at a time (``FrameLoop``).
    """

    def __init__(self, course: Course, world_config: WorldConfig | None = None, config: AutopilotConfig | None = None,
                 person: PersonConfig | None = None, hold_timeout_s: float = HOLD_TIMEOUT_S,
                 repeat_timeout_s: float = REPEAT_TIMEOUT_S):
        self.autopilot = Autopilot(course, world_config, config)
        self.course, self.world_config, self.config = self.autopilot.course, self.autopilot.world_config, \
            self.autopilot.config
        self.yaw_rates_radps = self.autopilot.yaw_rates_radps
        self.person = PersonModel(person)
        self.keys = KeyState(self.world_config.max_yaw_rate_radps, hold_timeout_s, repeat_timeout_s)
        self.reset()

    @property
    def target_index(self) -> int:
        return self.autopilot.target_index

    @target_index.setter
    def target_index(self, index: int) -> None:
        self.autopilot.target_index = index  # a robot taken over is aimed at its own target (Takeover)

    @property
    def aim_points(self) -> np.ndarray:
        return self.autopilot.aim_points

    @property
    def side(self) -> int:
        return self.autopilot.side

    @property
    def desired_heading_rad(self) -> float:
        return self.autopilot.desired_heading_rad

    def now_s(self) -> float:
        """The time of the next frame ``act`` answers (s of sim time)."""
        return self.frame / self.world_config.frame_rate_hz

    def reset(self) -> None:
        """As new: the Autopilot back to the first target, the person as seeded, no key held, frame 0."""
        self.autopilot.reset()
        self.person.reset()
        self.keys.release()
        self.frame = 0
        self.wanted = STRAIGHT
        self.last_keys: list[str] = []

    def act(self, pose_xyyaw, velocity_body=None, true_wind_map=None) -> int:
        """The action index (0 left, 1 straight, 2 right) the person's keys command at this frame."""
        now_s = self.now_s()
        self.wanted = self.autopilot.act(pose_xyyaw, velocity_body, true_wind_map)
        self.last_keys = self.person.step(now_s, self.wanted)
        for key in self.last_keys:
            self.keys.press(key, now_s)
        self.frame += 1
        return ACTION_OF_TURN[self.keys.held(now_s)]

    def state(self) -> dict:
        """What the teacher remembers between frames, as JSON values (``restore`` takes them back)."""
        k = self.keys
        return {"autopilot": self.autopilot.state(), "person": self.person.state(), "frame": self.frame,
                "wanted": self.wanted, "keys": [k.direction, _finite_or_none(k.held_since_s),
                                                _finite_or_none(k.held_until_s)]}

    def restore(self, state: dict) -> None:
        """Undo ``state()``; the caller has checked the values."""
        self.autopilot.restore(state["autopilot"])
        self.person.restore(state["person"])
        self.frame, self.wanted = int(state["frame"]), int(state["wanted"])
        direction, since, until = state["keys"]
        self.keys.direction = int(direction)
        self.keys.held_since_s, self.keys.held_until_s = _float_or(since, -math.inf), _float_or(until, -math.inf)
        self.last_keys = []
