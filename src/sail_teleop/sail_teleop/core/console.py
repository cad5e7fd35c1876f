"""What the teacher's web console shows and how its keys become key names, free of ROS.

``ConsoleState`` gathers the world (course and boats from the world description), each boat's
pose, speed, track, current target, rounds, clean rounds (completed without a boundary contact since the
last) and contacts, the agent's phase, progress (``sail_teleop.core.progress``) and summed-reward rows, and
what teleop_node's keys steer (``sail_teleop.core.steering``). ``take_news()`` gives the lines the node logs:
each phase change, release and round once.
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

from sail_teleop.core.progress import TeachingProgress
from sail_teleop.core.steering import steering_text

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
    clean_rounds: int = 0  # rounds completed without a boundary contact since the last round
    contacts: int = 0
    touched: bool = False  # a boundary contact since the last round: the round under way is not clean
    last_point: tuple[float, float] | None = None

    def values(self) -> dict:
        x, y, yaw = self.pose if self.pose is not None else (None, None, None)
        return {"x": x, "y": y, "yaw": yaw, "speed": self.speed_mps, "yaw_rate": self.yaw_rate_radps,
                "target": self.target, "rounds": self.rounds, "clean_rounds": self.clean_rounds,
                "contacts": self.contacts}

    def put_back(self) -> None:
        """The boat was put back (a reset, a restarted world): its first target is current, its track breaks."""
        self.target = 0
        if self.last_point is not None:
            self.track.append(None)
            self.last_point = None

    def count_round(self) -> None:
        self.rounds += 1
        self.clean_rounds += not self.touched
        self.touched = False

    def count_contact(self, resets_to_start: bool) -> None:
        self.contacts += 1
        self.touched = True
        if resets_to_start:
            self.target = 0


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


def boats_message(boats: dict[str, BoatView], target_names: list[str], cursor: Cursor) -> dict:
    """Each boat's current values and the track points after those the page at ``cursor`` has (moved on)."""
    message = {}
    for name, view in boats.items():
        start, points = view.track.since(cursor.tracks.get(name, 0))
        values = view.values()
        values["target_name"] = target_names[view.target] if target_names else None
        message[name] = {**values, "track_from": start, "track": points}
        cursor.tracks[name] = view.track.total
    return message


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
        self.progress = TeachingProgress()
        self.steering: dict | None = None  # teleop_node's ~/steering, None before it is heard
        self._news: list[str] = []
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
            self.progress.set_frame_rate(world.frame_rate_hz)
            self.version += 1

    def restart(self) -> None:
        """A sim (re)started the world: every boat is back on its first target, its track breaks, its round
        starts anew."""
        with self._lock:
            for boat in self.boats.values():
                boat.put_back()
                boat.touched = False
            self.progress.restart()
            self.version += 1

    @property
    def phase(self) -> str | None:
        return self.progress.phase

    def on_odom(self, boat: str, pose: tuple[float, float, float], velocity_body: tuple[float, float],
                yaw_rate_radps: float, frame: int) -> None:
        with self._lock:
            view = self.boats.get(boat)
            if view is None:
                return
            x, y, _ = pose
            if view.pose is not None and math.hypot(x - view.pose[0], y - view.pose[1]) > RESET_JUMP_M:
                view.put_back()
            view.pose = pose
            view.speed_mps = math.hypot(*velocity_body)
            view.yaw_rate_radps = yaw_rate_radps
            last = view.last_point
            if last is None or math.hypot(x - last[0], y - last[1]) >= self.track_spacing_m:
                view.last_point = (x, y)
                view.track.append([round(x, 2), round(y, 2)])
            self.frame = frame
            if boat == self.teacher_boat:
                self.progress.on_teacher_frame(frame)
            self.version += 1

    def on_event(self, boat: str, event: str) -> None:
        """A sim event: ``target_reached:<name>`` makes the next target current, ``round_complete`` and
        ``boundary_contact`` count (a contact puts the boat back on its first target when the world resets
        boats on contact); a round is clean when no contact came since the last."""
        kind, _, detail = event.partition(":")
        with self._lock:
            view = self.boats.get(boat)
            if view is None:
                return
            if kind == "target_reached" and detail in self.target_names:
                view.target = (self.target_names.index(detail) + 1) % len(self.target_names)
            elif kind == "round_complete":
                view.count_round()
                if boat == self.teacher_boat:
                    self.progress.on_teacher_round(self.frame)
                else:
                    self._news.append(f"{boat}: round {view.rounds} done, {view.clean_rounds} clean")
            elif kind == "boundary_contact":
                view.count_contact(self.contact_resets)
            else:
                return
            self.version += 1

    def on_phase(self, phase: str) -> None:
        with self._lock:
            self.progress.on_phase(phase, self.frame)
            self.version += 1

    def on_progress(self, progress: dict) -> None:
        """The agent's progress, checked by ``sail_teleop.core.progress.parse_progress``."""
        with self._lock:
            self.progress.on_progress(progress, self.frame)
            self.version += 1

    def on_steering(self, status: dict) -> None:
        """teleop_node's ``~/steering`` (``sail_teleop.core.steering.parse_steering``)."""
        with self._lock:
            self.steering = status
            self.version += 1

    def take_news(self) -> list[str]:
        """The lines to log since the last call: phase changes, the release, teaching rounds, robots' rounds."""
        with self._lock:
            news, self._news = self.progress.news() + self._news, []
            return news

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
                       "keys": {"sent": self.keys_sent, "last": self.last_key},
                       "progress": self.progress.view(self.frame),
                       "steering": {"status": self.steering, "text": steering_text(self.steering, self.teacher_boat)}}
            if reset:
                message["keys"].update(named=BROWSER_KEYS, captured=CAPTURED_KEYS,
                                       repeat_interval_ms=round(self.repeat_interval_s * 1000))
                message["track_points"] = self.track_points
            if self.world is not None and not cursor.world:
                message["world"] = self.world
            message["boats"] = boats_message(self.boats, self.target_names, cursor)
            start, rows = self.rewards.since(cursor.rewards)
            message["rewards"] = {"from": start, "rows": rows}
            cursor.rewards = self.rewards.total
            cursor.world = self.world is not None
            cursor.version = self.version
            return message, cursor

    def snapshot(self) -> dict:
        """Everything, as a new page gets it."""
        return self.update(None)[0]
