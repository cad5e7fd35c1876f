"""Which boat the teacher's keys steer, free of ROS: the teacher's own boat, or a robot the teacher takes over.

The selection travels as key names on ``/keyboard/key``, so the terminal's ``keyboard_node`` and the browser
console select alike: ``1``, ``2``, ... select the robots of teleop_node's ``takeover_boats`` in that order,
``0`` or ``t`` gives the keys back to the teacher's own boat. ``Steering`` also knows whether the teacher has
started: with ``wait_for_first_key`` the teacher boat gets no command before the first key bound to a turn or a
stop, so that it does not sail off before the person at the keys is ready.
"""

from __future__ import annotations

from collections.abc import Sequence
import json

TEACHER_KEYS = ("0", "t")  # give the keys back to the teacher's own boat
MAX_ROBOTS = 9  # selected by the digits 1..9
START_TEXT = "press an arrow key to start"


def selection_keys(robots: Sequence[str]) -> dict[str, str | None]:
    """Each selection key and the boat it selects: a robot by name, None for the teacher's own boat."""
    keys: dict[str, str | None] = dict.fromkeys(TEACHER_KEYS)
    keys.update({str(i + 1): robot for i, robot in enumerate(robots)})
    return keys


class Steering:
    """The boat the keys steer and whether the teacher has started; turns the held keys' yaw rate into the
    teacher boat's command and one takeover record per robot."""

    def __init__(self, robots: Sequence[str] = (), wait_for_first_key: bool = True):
        self.robots = tuple(robots)
        if len(self.robots) > MAX_ROBOTS:
            raise ValueError(f"at most {MAX_ROBOTS} robots can be taken over (keys 1..9), got {len(self.robots)}")
        if len(set(self.robots)) != len(self.robots) or any(not r for r in self.robots):
            raise ValueError(f"robots to take over must be distinct names, got {list(self.robots)}")
        self.keys = selection_keys(self.robots)
        self.selected: str | None = None  # None: the teacher's own boat
        self.started = not wait_for_first_key

    def selects(self, key: str) -> bool:
        """Whether ``key`` is a selection key."""
        return key in self.keys

    def select(self, key: str) -> bool:
        """Steer the boat of selection key ``key``; True when that changed the boat the keys steer."""
        boat = self.keys[key]
        changed = boat != self.selected
        self.selected = boat
        return changed

    def start(self) -> bool:
        """The teacher pressed a key bound to a turn or a stop; True when that is the first."""
        first = not self.started
        self.started = True
        return first

    def teacher_yaw_rate(self, held_radps: float) -> float | None:
        """The teacher boat's command for the held keys' yaw rate: None before the start (nothing is published),
        0 (straight) while a robot is taken over."""
        if not self.started:
            return None
        return held_radps if self.selected is None else 0.0

    def takeover_values(self, held_radps: float) -> list[tuple[float, float]]:
        """(in_control, yaw rate) of each robot, in order: 1 and the held keys' yaw rate for the selected one, 0 and
        0 for the others."""
        return [(1.0, float(held_radps)) if robot == self.selected else (0.0, 0.0) for robot in self.robots]

    def status(self) -> dict:
        """What teleop_node publishes on ``~/steering`` (JSON): started, the boat steered (None: the teacher's own),
        the robots in the order of their keys."""
        return {"started": self.started, "selected": self.selected, "robots": list(self.robots),
                "teacher_keys": list(TEACHER_KEYS)}


def parse_steering(text: str) -> dict:
    """teleop_node's ``~/steering`` message checked (as ``Steering.status`` makes it); raises ValueError saying what
    is wrong."""
    try:
        status = json.loads(text)
    except ValueError as exc:
        raise ValueError(f"not JSON: {exc}") from None
    if not isinstance(status, dict) or type(status.get("started")) is not bool:
        raise ValueError("not an object with started true or false")
    robots = status.get("robots")
    if not isinstance(robots, list) or not all(isinstance(r, str) for r in robots):
        raise ValueError("robots is not a list of names")
    if status.get("selected") is not None and status["selected"] not in robots:
        raise ValueError(f"selected {status.get('selected')!r} is not among the robots {robots}")
    return {"started": status["started"], "selected": status.get("selected"), "robots": robots,
            "teacher_keys": list(TEACHER_KEYS)}


def steering_text(status: dict | None, teacher_boat: str) -> str:
    """One line for the console: what the keys steer, and the call to start while the teacher has not."""
    if status is None:
        return f"{START_TEXT} (teleop_node not heard yet)"
    selected = status.get("selected")
    if selected is None:
        steered = f"the keys steer {teacher_boat}"
    else:
        steered = f"the keys steer {selected} (taken over; 0 or t gives the keys back to {teacher_boat})"
    return steered if status.get("started") else f"{START_TEXT}; {steered}"
