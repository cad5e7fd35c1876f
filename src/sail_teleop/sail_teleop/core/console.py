"""What the teacher's web console shows and how its keys become key names, free of ROS.

``ConsoleState`` gathers the world (course and boats from the world description), each boat's
pose, speed, track, current target, rounds and contacts, the agent's phase and summed-reward rows.
``update(cursor)`` gives one page the JSON-ready message of what changed since its cursor: the
first message holds everything (``reset``), later ones only the new track points and reward rows
besides the current values, so several pages can follow at a few messages per second each.
Callers on several threads share one state: every method takes its lock.

``key_name(browser_key)`` maps a browser's ``KeyboardEvent.key`` to the key names ``keyboard_node``
publishes (``left``, ``right``, ``up``, ``down``, ``space``, ...), so ``teleop_node`` cannot tell
the page from the terminal.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import math
import threading

from sail_common.world import WorldDescription

# KeyboardEvent.key values with a name of keyboard_node's; any other single character is itself.
BROWSER_KEYS = {
    "ArrowLeft": "left", "ArrowRight": "right", "ArrowUp": "up", "ArrowDown": "down",
    " ": "space", "Spacebar": "space", "Escape": "escape", "Esc": "escape",
    "Enter": "enter", "Tab": "tab", "Backspace": "backspace",
}
# Keys the page keeps from the browser (no scrolling on arrows or space); others keep their browser meaning.
CAPTURED_KEYS = ("ArrowLeft", "ArrowRight", "ArrowUp", "ArrowDown", " ")

RESET_JUMP_M = 5.0  # a boat that moves farther in one odom was put back (a reset): its track breaks, target 0
TRACK_SPACING_M = 0.5  # a track point when the boat has moved this far from the last one
TRACK_POINTS = 4000  # track points kept per boat
REWARD_ROWS = 10_000  # summed-reward rows kept


def key_name(browser_key: str) -> str | None:
    """keyboard_node's name for a browser key (``ArrowLeft`` -> ``left``), or None for a key it has no name for
    (modifiers, function keys, ...)."""
    if browser_key in BROWSER_KEYS:
        return BROWSER_KEYS[browser_key]
    if len(browser_key) == 1 and browser_key.isprintable():
        return browser_key
    return None


class Tail:
    """The newest ``maxlen`` items of an append-only sequence, with the running count of every item ever
    appended, so that a reader can ask for the items after the ``n`` it has seen."""

    def __init__(self, maxlen: int):
        self.items: deque = deque(maxlen=maxlen)
        self.total = 0

    def append(self, item) -> None:
        self.items.append(item)
        self.total += 1

    def since(self, seen: int) -> tuple[int, list]:
        """(index of the first item returned, the items after the first ``seen``); older ones may be gone."""
        first = self.total - len(self.items)
        start = max(seen, first)
        return start, list(self.items)[start - first:]


@dataclass
class BoatView:
    """One boat as the page shows it; the track holds [x, y] points and None where it breaks."""

    track: Tail
    pose: tuple[float, float, float] | None = None  # x m, y m, yaw rad (ENU)
    speed_mps: float = 0.0
    yaw_rate_radps: float = 0.0
    target: int = 0
    rounds: int = 0
    contacts: int = 0
    last_point: tuple[float, float] | None = None

    def values(self) -> dict:
        x, y, yaw = self.pose if self.pose is not None else (None, None, None)
        return {"x": x, "y": y, "yaw": yaw, "speed": self.speed_mps, "yaw_rate": self.yaw_rate_radps,
                "target": self.target, "rounds": self.rounds, "contacts": self.contacts}


@dataclass
class Cursor:
    """What one page has been sent so far."""

    version: int = -1
    world: bool = False
    tracks: dict[str, int] = field(default_factory=dict)
    rewards: int = 0


def world_view(world: WorldDescription) -> dict:
    """The part of the world description the page draws: boundary, targets in order, boats, wind."""
    course = world.course
    return {
        "boundary": course["boundary"],
        "targets": [{"name": name, "polygon": polygon} for name, polygon in course["targets"].items()],
        "boats": list(world.boats),
        "frame_rate_hz": world.frame_rate_hz,
        "turn_rate_radps": world.turn_rate_radps,
        "wind_from_deg": world.world.get("true_wind_from_deg"),
        "wind_speed_mps": world.world.get("true_wind_speed_mps"),
    }


class ConsoleState:
    """The console's model, fed by the node's callbacks and read by every page's stream."""

    def __init__(self, teacher_boat: str = "teacher", track_points: int = TRACK_POINTS,
                 track_spacing_m: float = TRACK_SPACING_M, repeat_interval_s: float = 0.05):
        self.teacher_boat = teacher_boat
        self.track_points = track_points
        self.track_spacing_m = track_spacing_m
        self.repeat_interval_s = repeat_interval_s
        self.world: dict | None = None
        self.boats: dict[str, BoatView] = {}
        self.target_names: list[str] = []
        self.contact_resets = False
        self.frame = 0
        self.phase: str | None = None
        self.rewards = Tail(REWARD_ROWS)
        self.keys_sent = 0
        self.last_key: str | None = None
        self.version = 0
        self._lock = threading.Lock()

    def set_world(self, world: WorldDescription) -> None:
        with self._lock:
            self.world = world_view(world)
            self.target_names = [t["name"] for t in self.world["targets"]]
            self.contact_resets = world.contact_resets_to_start
            self.boats = {b: BoatView(Tail(self.track_points)) for b in world.boats}
            self.version += 1

    def restart(self) -> None:
        """A sim (re)started the world: every boat is back on its first target, its track breaks."""
        with self._lock:
            for boat in self.boats.values():
                self._put_back(boat)
            self.version += 1

    @staticmethod
    def _put_back(boat: BoatView) -> None:
        boat.target = 0
        if boat.last_point is not None:
            boat.track.append(None)
            boat.last_point = None

    def on_odom(self, boat: str, pose: tuple[float, float, float], velocity_body: tuple[float, float],
                yaw_rate_radps: float, frame: int) -> None:
        with self._lock:
            view = self.boats.get(boat)
            if view is None:
                return
            x, y, _ = pose
            if view.pose is not None and math.hypot(x - view.pose[0], y - view.pose[1]) > RESET_JUMP_M:
                self._put_back(view)
            view.pose = pose
            view.speed_mps = math.hypot(*velocity_body)
            view.yaw_rate_radps = yaw_rate_radps
            last = view.last_point
            if last is None or math.hypot(x - last[0], y - last[1]) >= self.track_spacing_m:
                view.last_point = (x, y)
                view.track.append([round(x, 2), round(y, 2)])
            self.frame = frame
            self.version += 1

    def on_event(self, boat: str, event: str) -> None:
        """A sim event: ``target_reached:<name>`` makes the next target current, ``round_complete`` and
        ``boundary_contact`` count (a contact puts the boat back on its first target when the world resets
        boats on contact)."""
        kind, _, detail = event.partition(":")
        with self._lock:
            view = self.boats.get(boat)
            if view is None:
                return
            if kind == "target_reached" and detail in self.target_names:
                view.target = (self.target_names.index(detail) + 1) % len(self.target_names)
            elif kind == "round_complete":
                view.rounds += 1
            elif kind == "boundary_contact":
                view.contacts += 1
                if self.contact_resets:
                    view.target = 0
            else:
                return
            self.version += 1

    def on_phase(self, phase: str) -> None:
        with self._lock:
            self.phase = phase
            self.version += 1

    def on_summed_reward(self, step: float, total: float) -> None:
        """One row of the agent's summed reward; a row not after the newest (a repeat of the latched one) is
        ignored."""
        with self._lock:
            if self.rewards.items and step <= self.rewards.items[-1][0]:
                return
            self.rewards.append([step, total])
            self.version += 1

    def on_key(self, name: str) -> None:
        with self._lock:
            self.keys_sent += 1
            self.last_key = name
            self.version += 1

    def update(self, cursor: Cursor | None = None) -> tuple[dict | None, Cursor]:
        """The message for a page at ``cursor`` (None: a new page, which gets everything) and its next cursor;
        the message is None when nothing changed."""
        with self._lock:
            if cursor is not None and cursor.version == self.version:
                return None, cursor
            reset = cursor is None
            cursor = Cursor() if cursor is None else cursor
            message = {"reset": reset, "frame": self.frame, "phase": self.phase, "teacher": self.teacher_boat,
                       "keys": {"sent": self.keys_sent, "last": self.last_key}, "boats": {}}
            if reset:
                message["keys"].update(named=BROWSER_KEYS, captured=CAPTURED_KEYS,
                                       repeat_interval_ms=round(self.repeat_interval_s * 1000))
                message["track_points"] = self.track_points
            if self.world is not None and not cursor.world:
                message["world"] = self.world
            for name, view in self.boats.items():
                start, points = view.track.since(cursor.tracks.get(name, 0))
                values = view.values()
                values["target_name"] = self.target_names[view.target] if self.target_names else None
                message["boats"][name] = {**values, "track_from": start, "track": points}
                cursor.tracks[name] = view.track.total
            start, rows = self.rewards.since(cursor.rewards)
            message["rewards"] = {"from": start, "rows": rows}
            cursor.rewards = self.rewards.total
            cursor.world = self.world is not None
            cursor.version = self.version
            return message, cursor

    def snapshot(self) -> dict:
        """Everything, as a new page gets it."""
        return self.update(None)[0]
