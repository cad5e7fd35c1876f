"""One person at the teacher's console, free of ROS: the teacher's own boat sailed by keys and, while it is
anchored, a robot in trouble taken over by its selection key, steered, and given back with ``0``.

``ConsolePerson`` is what person_node types on ``/keyboard/key`` for teleop_node: a ``Takeover`` proposes the
robot, a reaction time later the person selects it, a ``PersonModel`` per boat types its arrow and stop keys.
The rules (timing, one keyboard, outside ANCHOR) are in the package README, under person_node.
"""

from __future__ import annotations

from dataclasses import replace
import math

import numpy as np

from sail_teleop.core.autopilot import LEFT, RIGHT, STRAIGHT
from sail_teleop.core.keys import KeyBindings
from sail_teleop.core.person import PersonModel
from sail_teleop.core.takeover import NOBODY, Takeover

TEACHER = -1  # the boat the keys steer when no robot is selected: the teacher's own
TEACHER_KEY = "0"  # gives the keys back to the teacher's boat (teleop_node's selection keys)
SELECTION_STREAM = 7919  # the selection generator's seed is (PersonConfig.seed, this): a stream of its own


def robot_seed(seed: int, row: int) -> int:
    """The seed of the hands that steer robot ``row`` (0: the first watched) of a person seeded ``seed``."""
    return seed * 1000 + 1 + row


class ConsolePerson:
    """The teacher's person (``person``, a ``PersonModel``) at the console with ``takeover`` (None: no robots, the
    keys are ``person``'s alone); see the module docstring. ``step`` once per frame."""

    def __init__(self, person: PersonModel, takeover: Takeover | None = None):
        self.person, self.takeover = person, takeover
        c = person.config
        robots = [] if takeover is None else [int(b) for b in takeover.robots]
        if len(robots) > 9:
            raise ValueError(f"at most 9 robots can be selected (keys 1..9), got {len(robots)}")
        self.selection_key = {b: str(row + 1) for row, b in enumerate(robots)}
        self.selection_key[TEACHER] = TEACHER_KEY
        bindings = KeyBindings((person.key_of[LEFT],), (person.key_of[RIGHT],), (person.stop_key,))
        self.hands = {b: PersonModel(replace(c, seed=robot_seed(c.seed, row)), bindings)
                      for row, b in enumerate(robots)}
        self.hands[TEACHER] = person
        self._mu, self._sigma = c.lognormal()
        self.rng = np.random.Generator(np.random.PCG64([c.seed, SELECTION_STREAM]))
        self.selected = TEACHER  # the boat the keys steer, as teleop_node knows it from the keys typed
        self.seen = TEACHER  # the boat the person wants to steer, as last seen
        self.pending: tuple[float, int] | None = None  # (due s, boat) of the selection decided, not yet typed
        self.ready_s = -math.inf  # the newest selection decision's due time
        self.now_s = -math.inf
        self.proposal = NOBODY  # the Takeover's (boat, action) of the last frame
        self.selections = 0  # selection keys typed

    def step(self, now_s: float, wanted: int, anchored: bool, sighting=None) -> list[str]:
        """The keys typed by ``now_s`` (s) for the teacher's boat wanting ``wanted`` and, with a ``Takeover``, the
        robots seen in ``sighting`` (a ``Sighting`` of the watched boats); ``anchored``: the teacher's boat is
        anchored (the agent's ANCHOR phase), so a robot may be taken over."""
        if now_s < self.now_s:  # a restarted sim: a selection not yet typed is forgotten
            self.pending, self.ready_s = None, -math.inf
        self.now_s = now_s
        self.proposal = NOBODY if self.takeover is None else self.takeover.propose(sighting)
        boat = self.proposal[0]
        want = boat if anchored and boat >= 0 else TEACHER
        if want != self.seen:
            self.seen = want
            self._decide(now_s)
        keys: list[str] = []
        if self.pending is not None and self.pending[0] <= now_s:
            due_s, target = self.pending
            self.pending = None
            if target != self.selected:
                keys += self.hands[self.selected].step(max(due_s, self._hands_now()), self._wanted(self.selected,
                                                                                                  wanted))
                keys.append(self.selection_key[target])
                self.selections += 1
                self.selected = target
                self.hands[target].let_go()
        return keys + self.hands[self.selected].step(now_s, self._wanted(self.selected, wanted))

    def _hands_now(self) -> float:
        """The time the selected boat's hands were last stepped at (their time does not run back)."""
        return self.hands[self.selected].now_s

    def _wanted(self, boat: int, wanted: int) -> int:
        """The action the person wants of ``boat``: the teacher's for its own, the pilot's for the robot proposed,
        straight for a robot no longer proposed."""
        if boat == TEACHER:
            return wanted
        return self.proposal[1] if self.proposal[0] == boat else STRAIGHT

    def _decide(self, now_s: float) -> None:
        """A change of the robot to take over seen: when the person types its selection key (two draws)."""
        c = self.person.config
        delay_s, late_u = float(self.rng.lognormal(self._mu, self._sigma)), float(self.rng.random())
        late = late_u < c.late_press_fraction
        due_s = now_s + max(delay_s, c.reaction_min_s) + (c.late_extra_s if late else 0.0)
        due_s = max(due_s, self.ready_s, self.hands[self.selected].ready_s)
        self.ready_s = due_s
        self.pending = (due_s, self.seen)
