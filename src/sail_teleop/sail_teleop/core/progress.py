"""How far the teaching has come, as the teacher's console shows it and logs it, free of ROS.

The agent publishes its progress (``sail_agent/progress``, JSON, ``parse_progress``) on every phase change and
every teacher round, and its phase (``sail_agent/phase``). ``TeachingProgress`` keeps both, the moment the robots
were last released (the phase ANCHOR or DONE: they sail on their own), and the teacher's observed round time
(``RoundTimer``), and says how long the person is still needed at the keys: the teacher rounds left before the
robots are next released times that round time. It shows what it knows when no progress message has come (the
phase alone, the teacher's rounds counted from its events). ``lines`` are the page's text; ``news`` the lines
the node logs, each phase change, release and teacher round once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import json

PHASES = ("record", "teach", "anchor", "done", "evaluate")
RELEASED_PHASES = ("anchor", "done")  # the robots sail on their own (the contract's ``released``)
SAILING_PHASES = (None, "record", "teach")  # the teacher sails its rounds (None: no agent heard yet)
COUNTS = ("step", "teacher_rounds", "teacher_rounds_left", "anchor_steps_left")


def parse_progress(text: str) -> dict:
    """The agent's progress message checked: ``phase`` one of PHASES, the COUNTS integers >= 0, ``released`` a
    bool; other keys are dropped. Raises ValueError saying what is wrong."""
    try:
        raw = json.loads(text)
    except ValueError as exc:
        raise ValueError(f"not JSON: {exc}") from None
    if not isinstance(raw, dict):
        raise ValueError("not a JSON object")
    if raw.get("phase") not in PHASES:
        raise ValueError(f"phase {raw.get('phase')!r} is not one of {list(PHASES)}")
    for name in COUNTS:
        value = raw.get(name)
        if type(value) is not int or value < 0:
            raise ValueError(f"{name} {value!r} is not an integer >= 0")
    if type(raw.get("released")) is not bool:
        raise ValueError(f"released {raw.get('released')!r} is not true or false")
    return {name: raw[name] for name in ("phase", *COUNTS, "released")}


def duration_text(seconds: float) -> str:
    """``45 s``, ``4 min 30 s``, ``1 h 5 min``: rounded to what a person reads at a glance."""
    s = max(0, round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60} s" if s % 60 else f"{s // 60} min"
    minutes = round(s / 60)
    return f"{minutes // 60} h {minutes % 60} min" if minutes % 60 else f"{minutes // 60} h"


@dataclass
class RoundTimer:
    """The teacher's round time in frames, as observed: a round is timed from the teacher's previous
    ``round_complete`` (or from the world's first second, when the console saw it) to the next; a round the
    teacher's anchoring interrupts, or a restart of the world, is not timed."""

    frame_rate_hz: float = 40.0
    mark: int | None = None  # the frame the round being timed began, None while no round is timed
    rounds: list[int] = field(default_factory=list)  # the timed rounds' frames
    seen: bool = False  # a teacher frame has been heard since the start or the last restart

    def on_frame(self, frame: int) -> None:
        if not self.seen:
            self.seen = True
            if frame < self.frame_rate_hz:  # the world's first second: the teacher's first round is whole
                self.mark = 0

    def on_round(self, frame: int) -> None:
        if self.mark is not None and frame > self.mark:
            self.rounds.append(frame - self.mark)
        self.mark = frame

    def interrupt(self) -> None:
        self.mark = None

    def restart(self) -> None:
        self.mark, self.seen = None, False

    def round_s(self) -> float | None:
        """The mean timed round in seconds, None before the first."""
        return sum(self.rounds) / len(self.rounds) / self.frame_rate_hz if self.rounds else None


class TeachingProgress:
    """The phase, the agent's progress, the robots' release and the teacher's round time (see the module
    docstring); ``frame`` arguments are the world's newest frame as the console heard it."""

    def __init__(self, frame_rate_hz: float = 40.0):
        self.frame_rate_hz = frame_rate_hz
        self.timer = RoundTimer(frame_rate_hz)
        self.phase: str | None = None
        self.progress: dict | None = None
        self.progress_frame = 0  # the frame at which the progress message came
        self.teacher_rounds_seen = 0  # the teacher's round_complete events heard
        self.released_at_step: int | None = None
        self.released_at_frame: int | None = None
        self._released = False
        self._news: list[str] = []

    def set_frame_rate(self, frame_rate_hz: float) -> None:
        self.frame_rate_hz = self.timer.frame_rate_hz = frame_rate_hz

    # --- what is heard ---------------------------------------------------------------------------

    def on_teacher_frame(self, frame: int) -> None:
        self.timer.on_frame(frame)

    def on_teacher_round(self, frame: int) -> None:
        self.teacher_rounds_seen += 1
        self.timer.on_round(frame)
        if self.progress is None:
            self._news.append(f"teacher: round {self.teacher_rounds_seen} done (rounds left unknown: no progress "
                              "from the agent yet)")

    def on_phase(self, phase: str, frame: int) -> None:
        self._set_phase(phase, frame, None)

    def on_progress(self, progress: dict, frame: int) -> None:
        """A message of ``parse_progress``."""
        old, self.progress, self.progress_frame = self.progress, progress, frame
        self._set_phase(progress["phase"], frame, progress["step"])
        rounds, left = progress["teacher_rounds"], progress["teacher_rounds_left"]
        if progress["phase"] in ("record", "teach") and rounds > 0 and (old is None or old["teacher_rounds"] != rounds):
            needed = self.needed_s()
            more = f"; about {duration_text(needed)} more at the keys" if needed is not None else ""
            self._news.append(f"teaching round {rounds} done, {left} left before the robots are released{more}")

    def restart(self) -> None:
        self.timer.restart()

    def _set_phase(self, phase: str, frame: int, step: int | None) -> None:
        if phase != self.phase:
            self.phase = phase
            self._news.append(f"phase {phase}" + (f" at step {step:,}" if step is not None else f" at frame {frame:,}"))
            if phase == "anchor":
                self.timer.interrupt()  # the round it interrupts is not a whole round
        released = self.released()
        if released and not self._released:
            self.released_at_step, self.released_at_frame = step, frame
            self._news.append(f"robots released {self.release_moment()}: they sail on their own")
        elif released and self.released_at_step is None:
            self.released_at_step = step  # the progress message after the phase's
        self._released = released

    # --- what follows ----------------------------------------------------------------------------

    def _current(self) -> dict | None:
        """The progress message, if it is of the current phase (the phase message may come first)."""
        return self.progress if self.progress is not None and self.progress["phase"] == self.phase else None

    def released(self) -> bool:
        current = self._current()
        return current["released"] if current is not None else self.phase in RELEASED_PHASES

    def teacher_rounds(self) -> int:
        return self.progress["teacher_rounds"] if self.progress is not None else self.teacher_rounds_seen

    def rounds_left(self) -> int | None:
        current = self._current()
        return current["teacher_rounds_left"] if current is not None else None

    def needed_s(self) -> float | None:
        """Seconds the person is still needed at the keys before the robots are next released, None if unknown."""
        left, round_s = self.rounds_left(), self.timer.round_s()
        if self.phase not in ("record", "teach") or left is None or round_s is None:
            return None
        return left * round_s

    def anchor_s_left(self, frame: int) -> float | None:
        current = self._current()
        if self.phase != "anchor" or current is None:
            return None
        return max(0, current["anchor_steps_left"] - (frame - self.progress_frame)) / self.frame_rate_hz

    def release_moment(self) -> str:
        if self.released_at_step is not None:
            return f"at step {self.released_at_step:,}"
        return f"at frame {self.released_at_frame:,}" if self.released_at_frame is not None else "before the console"

    def news(self) -> list[str]:
        """The lines to log since the last call."""
        news, self._news = self._news, []
        return news

    def view(self, frame: int) -> dict:
        """The page's part: the values and the lines of text."""
        return {"phase": self.phase, "known": self.progress is not None, "teacher_rounds": self.teacher_rounds(),
                "teacher_rounds_left": self.rounds_left(), "released": self.released(),
                "released_at_step": self.released_at_step, "released_at_frame": self.released_at_frame,
                "round_s": self.timer.round_s(), "needed_s": self.needed_s(),
                "anchor_s_left": self.anchor_s_left(frame), "lines": self.lines(frame)}

    def lines(self, frame: int) -> list[str]:
        """What the page shows: the teaching rounds, then the release or how long the person is still needed."""
        left = self.rounds_left()
        if self.progress is None:
            rounds = (f"teacher rounds: {self.teacher_rounds_seen} done (rounds left unknown: no progress from the "
                      "agent yet)")
        elif left is not None and self.phase in ("record", "teach"):
            rounds = f"teaching rounds: {self.teacher_rounds()} done, {left} left before the robots are released"
        else:
            rounds = f"teaching rounds: {self.teacher_rounds()} done"
        return [rounds, *self._state_lines(frame)]

    def _state_lines(self, frame: int) -> list[str]:
        if self.phase is None:
            return ["waiting for the agent's phase"]
        if self.phase == "anchor":
            anchored = self.anchor_s_left(frame)
            tail = f"; your boat is anchored for about {duration_text(anchored)} more" if anchored is not None else ""
            return [f"robots released {self.release_moment()}: they sail on their own{tail}"]
        if self.phase in ("done", "evaluate"):
            what = "done" if self.phase == "done" else "evaluation"
            return [f"{what}: the robots sail on their own; you are not needed at the keys"]
        lines = [self._needed_line()]
        if self.released_at_frame is not None:
            lines.append(f"robots last released {self.release_moment()}")
        return lines

    def _needed_line(self) -> str:
        left, round_s, needed = self.rounds_left(), self.timer.round_s(), self.needed_s()
        if needed is not None:
            return (f"you are needed at the keys for about {duration_text(needed)} more ({left} rounds x "
                    f"{duration_text(round_s)} a round)")
        if left is not None:
            return f"you are needed at the keys for {left} more rounds (the round time is known after your first round)"
        return "how long you are needed at the keys is known once the agent reports its progress"
