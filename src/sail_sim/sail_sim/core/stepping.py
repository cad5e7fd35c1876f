"""When the sim steps: the lockstep start and timeouts, and the realtime schedule.

``Lockstep``: frame 0 is published once the graph is ready (the node says who is not) or after
``start_timeout_s``; after that a frame is stepped as soon as ``Answers.offer`` completes it, or
when ``timed_out`` finds its timeout run out. ``RealtimeSchedule``: frame k is due k periods
after the start; a tick that comes late steps every frame due by then, at most
``max_catch_up_frames`` at once (the rest is given up, so sim time keeps to wall time).
``Pacing``: lockstep's pacers, nodes that must take every frame's messages (a bag recorder) but do
not answer; a frame is published only while each is at most ``window_frames`` behind it.
Pure Python; the clock (seconds, monotonic) is injected.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from sail_common.frames import Frame

from sail_sim.core.answers import Answers

MAX_CATCH_UP_FRAMES = 8  # realtime: at most 0.2 s of frames stepped at once after a stall


class Lockstep:
    """The lockstep start gate, and the frames stepped because their answers did not all come in time."""

    def __init__(self, answers: Answers, start_timeout_s: float, clock: Callable[[], float]):
        self._answers = answers
        self._clock = clock
        self._start_deadline_s = clock() + start_timeout_s
        self.started = False
        self.timeouts = 0  # frames stepped after their timeout, without every awaited answer

    def start_due(self, unready: Sequence[str]) -> bool:
        """Whether frame 0 is to be published now: nothing is ``unready``, or the start timeout ran out."""
        if self.started or (unready and self._clock() < self._start_deadline_s):
            return False
        self.started = True
        return True

    def timed_out(self) -> list[Frame]:
        """The frames to step now without their missing answers (see ``Frame.missing``)."""
        frames = self._answers.poll()
        self.timeouts += len(frames)
        return frames


class RealtimeSchedule:
    """Which frames are due on a wall clock at ``rate_hz``, and how many were late or given up."""

    def __init__(self, rate_hz: float, clock: Callable[[], float], max_catch_up_frames: int = MAX_CATCH_UP_FRAMES):
        self.period_s = 1.0 / rate_hz
        self.max_catch_up_frames = max_catch_up_frames
        self._clock = clock
        # Taken before the node's timer starts, so a tick on time finds exactly its frame due.
        self.start_s = clock()
        self.late_frames = 0  # frames stepped more than a period behind schedule
        self.given_up_frames = 0  # frames never stepped: too far behind

    def due(self, frame: int) -> int:
        """How many frames to step now, the world being at ``frame``."""
        behind = int((self._clock() - self.start_s) / self.period_s) - frame
        if behind > self.max_catch_up_frames:
            skipped = behind - self.max_catch_up_frames
            self.given_up_frames += skipped
            self.start_s += skipped * self.period_s
            behind = self.max_catch_up_frames
        if behind > 1:
            self.late_frames += behind - 1
        return max(behind, 0)


class Pacing:
    """Lockstep's pacers and the frames they hold back.

    Each pacer reports the newest frame whose messages it has all taken (``report``). Frame f may be
    published (``may_publish``) once every pacer has taken frame f - ``window_frames``: a pacer never
    falls further behind than that, so a reliable publisher whose history keeps more frames than the
    window never drops a message it has not delivered to it. A pacer that holds a frame for
    ``timeout_s`` is passed over (counted in ``timeouts``) until its reports catch up to the window again.
    """

    def __init__(self, names: Sequence[str], window_frames: int, timeout_s: float, clock: Callable[[], float]):
        if window_frames < 1:
            raise ValueError(f"window_frames must be at least 1, not {window_frames}")
        self.window_frames = window_frames
        self._timeout_s = timeout_s
        self._clock = clock
        self._taken = dict.fromkeys(names, -1)  # the newest frame each pacer has taken all of
        self._passed_over: set[str] = set()
        self._held: tuple[int, float] | None = None  # the frame refused, and since when
        self._frame = 0  # the newest frame asked about
        self.timeouts = 0  # times a pacer was passed over

    def report(self, name: str, frame: int) -> None:
        """Pacer ``name`` has taken every message of ``frame`` and of the frames before it."""
        if frame > self._taken[name]:
            self._taken[name] = frame
        if name in self._passed_over and frame >= self._frame - self.window_frames:
            self._passed_over.discard(name)

    def behind(self, frame: int) -> list[str]:
        """The pacers (not passed over) that have not yet taken frame ``frame`` - window."""
        return [n for n, taken in self._taken.items()
                if taken < frame - self.window_frames and n not in self._passed_over]

    def may_publish(self, frame: int) -> bool:
        """Whether ``frame`` may be published now; the first refusal of a frame starts its timeout, and
        once it has run out the pacers behind are passed over and the frame may be published."""
        self._frame = frame
        behind = self.behind(frame)
        if not behind:
            self._held = None
            return True
        now = self._clock()
        if self._held is None or self._held[0] != frame:
            self._held = (frame, now)
        if now - self._held[1] < self._timeout_s:
            return False
        self._passed_over.update(behind)
        self.timeouts += 1
        self._held = None
        return True
