"""Group the messages of one frame by their stamp: the one pairing core of every node.

Every per-frame message of the graph carries its frame's ``header.stamp`` (the sim stamps its
outputs, perception stamps a state with its scans' stamp, a controller stamps its command with
the frame it answers). A node that needs several messages of one frame (perception: two scans
and the wind; the agent: each boat's state, reward and odom; the sim: every boat's answer)
offers each message as a *part* of the frame named by its stamp, and ``FrameAssembler`` hands
frames back, in stamp order, once they are complete or can no longer complete.

Rules (each part comes from one stream, and one stream delivers in order):

- A frame is released *complete* as soon as it holds every part.
- When a frame is released, every older open frame is released first, incomplete: each of its
  parts comes from a stream that has already delivered a newer frame's part, so nothing of it
  can still arrive.
- A frame open for ``timeout_s`` (of the injected clock) is released incomplete by ``poll()``.
- At most ``capacity`` frames are open; opening one more releases the oldest, incomplete.
- A part for a frame already released is *late*, a second one of the same part *duplicate*;
  both are dropped. With ``open_on_part=False`` frames open only by ``open(stamp)`` (the sim
  opens the frame it publishes) and a part of any other frame is *unknown* and dropped.
- With a ``window_ns``, the frames kept are bounded around the current one, the newest
  released: a part of a frame more than ``window_ns`` after it is *ahead*, more than
  ``window_ns`` before it *behind*; neither opens a frame, and open frames that fall ahead of
  the window when it moves are dropped, so a stamp far in the future can neither fill the
  buffer nor stop the frames. Such frames are collected apart (at most ``capacity``); when
  ``follow_after`` of them complete in a row, each within the window of the one before, the
  stamps have jumped for real (the sim restarted, or the first frame ever seen was far off):
  the assembler forgets its frames, counts a *jump*, goes on from the last of them and hands it
  back with ``Frame.after_jump``. ``jumps`` lists (from stamp, to stamp) of every jump.
- ``restart()`` is told of a new world (a restarted sim's world description): it forgets its
  frames and offers again the parts kept outside the window behind it, since the new world's
  first frames may arrive before the news of it (they travel on other topics) and would otherwise
  be lost. A restarted sim counts its frames from its start, behind the old ones; a part kept
  ahead of the window cannot be the new world's, and is forgotten with the rest.

``keep_incomplete`` decides whether incomplete frames are handed back (the agent steps a frame
without a silent boat) or only counted (perception cannot make a state from part of a frame).
Every outcome is counted in ``counts``: ``complete``; ``incomplete``, each also under why
(``superseded`` by a newer frame, ``timed_out``, ``evicted``); ``late``, ``duplicate``, ``unknown``,
``ahead``, ``behind``, ``jumped``.
Pure Python; the clock is injected, so tests need no DDS and no wall time.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass, field

COMPLETE = "complete"
INCOMPLETE = "incomplete"
TIMED_OUT = "timed_out"
EVICTED = "evicted"
LATE = "late"
DUPLICATE = "duplicate"
UNKNOWN = "unknown"
SUPERSEDED = "superseded"
AHEAD = "ahead"
BEHIND = "behind"
JUMPED = "jumped"
FRAME_WINDOW_NS = 2_000_000_000  # the nodes' frame window: 2 s of sim time either side of the current frame
FOLLOW_AFTER = 3  # frames outside the window that must complete in a row before the assembler follows them


def jump_message(assembler: FrameAssembler) -> str:
    """The log line of the assembler's last jump of the stamps."""
    before, after = assembler.jumps[-1]
    return f"frame stamps jumped from {before} ns to {after} ns (a restarted sim?): following the new frames"


@dataclass(frozen=True)
class Frame:
    """A released frame: its stamp (integer ns), the parts that came, and whether that is all."""

    stamp: int
    parts: dict
    complete: bool
    after_jump: bool = False  # the first frame after the stamps jumped: nothing before it continues into it

    def missing(self, wanted: Iterable[Hashable]) -> list:
        """The parts of ``wanted`` this frame lacks, in the order given."""
        return [p for p in wanted if p not in self.parts]


@dataclass
class _Open:
    opened_s: float
    timeout_s: float | None
    parts: dict = field(default_factory=dict)


class FrameAssembler:
    """Collects the parts of frames keyed by stamp and releases whole frames in stamp order."""

    def __init__(self, parts: Iterable[Hashable], clock: Callable[[], float], *, timeout_s: float | None = None,
                 capacity: int = 8, keep_incomplete: bool = True, open_on_part: bool = True,
                 window_ns: int | None = None, follow_after: int = FOLLOW_AFTER):
        self.parts = tuple(parts)
        if not self.parts:
            raise ValueError("a frame needs at least one part")
        if capacity < 1:
            raise ValueError(f"capacity must be at least 1, got {capacity}")
        if window_ns is not None and window_ns <= 0 or follow_after < 1:
            raise ValueError(f"window_ns must be positive and follow_after at least 1, got {window_ns}, "
                             f"{follow_after}")
        self._wanted = frozenset(self.parts)
        self._clock = clock
        self.timeout_s = timeout_s
        self.capacity = capacity
        self.keep_incomplete = keep_incomplete
        self.open_on_part = open_on_part
        self.window_ns = window_ns
        self.follow_after = follow_after
        self._open: dict[int, _Open] = {}
        self._outside: dict[int, dict] = {}  # parts of frames outside the window, oldest first
        self._run: list[tuple[int, dict]] = []  # (stamp, parts) of the outside frames completed in a row
        self.last_released: int | None = None
        self.jumps: list[tuple[int | None, int]] = []
        self.counts: Counter[str] = Counter()

    @property
    def open_stamps(self) -> list[int]:
        """Stamps of the frames still open, oldest first."""
        return sorted(self._open)

    def open(self, stamp: int, timeout_s: float | None = None) -> list[Frame]:
        """Open the frame ``stamp`` now (its timeout, if given, replaces the default); return releases."""
        if self._is_late(stamp) or stamp in self._open:
            return []
        released = self._make_room()
        if not self._is_late(stamp):  # making room may have released a newer frame than this one
            self._open[stamp] = _Open(self._clock(), self.timeout_s if timeout_s is None else timeout_s)
        return released

    def offer(self, stamp: int, part: Hashable, value: object) -> list[Frame]:
        """Add ``value`` as ``part`` of frame ``stamp``; return the frames this releases."""
        if part not in self._wanted:
            raise KeyError(f"unknown part {part!r}; a frame has {list(self.parts)}")
        outside = self._outside_window(stamp)
        if outside is not None:
            return self._offer_outside(stamp, part, value, outside)
        if self._is_late(stamp):
            self.counts[LATE] += 1
            return []
        released: list[Frame] = []
        entry = self._open.get(stamp)
        if entry is None:
            if not self.open_on_part:
                self.counts[UNKNOWN] += 1
                return []
            released = self.open(stamp)
            entry = self._open.get(stamp)
            if entry is None:
                self.counts[LATE] += 1
                return released
        if part in entry.parts:
            self.counts[DUPLICATE] += 1
            return released
        entry.parts[part] = value
        if len(entry.parts) == len(self._wanted):
            released += self._release_through(stamp, COMPLETE)
        return released

    def poll(self) -> list[Frame]:
        """Release the frames whose timeout has run out (and every older one)."""
        now = self._clock()
        expired = [s for s, e in self._open.items() if e.timeout_s is not None and now - e.opened_s >= e.timeout_s]
        return self._release_through(max(expired), TIMED_OUT) if expired else []

    def release_through(self, stamp: int) -> list[Frame]:
        """Release every open frame up to and including ``stamp`` now (realtime: its deadline passed)."""
        older = [s for s in self._open if s <= stamp]
        return self._release_through(max(older), TIMED_OUT) if older else []

    def reset(self) -> None:
        """Forget every open frame and the last released stamp (a new world starts its stamps anew)."""
        self._open.clear()
        self._outside.clear()
        self._run = []
        self.last_released = None

    def restart(self) -> list[Frame]:
        """A new world starts its stamps anew: ``reset``, then offer again, oldest first, what was kept
        behind the window (parts, and outside frames completed in a row): the new world's frames that
        came before the news of it. Returns the frames this releases."""
        behind = None if self.window_ns is None or self.last_released is None else self.last_released - self.window_ns
        kept = [] if behind is None else sorted(
            (f for f in self._run + list(self._outside.items()) if f[0] < behind), key=lambda frame: frame[0])
        self.reset()
        return [frame for stamp, parts in kept for part, value in parts.items()
                for frame in self.offer(stamp, part, value)]

    def _outside_window(self, stamp: int) -> str | None:
        """AHEAD or BEHIND when ``stamp`` is outside the window around the newest released frame."""
        if self.window_ns is None or self.last_released is None:
            return None
        offset = stamp - self.last_released
        return AHEAD if offset > self.window_ns else BEHIND if offset < -self.window_ns else None

    def _offer_outside(self, stamp: int, part: Hashable, value: object, where: str) -> list[Frame]:
        """Keep a part outside the window apart; follow the outside frames once enough complete in a row."""
        self.counts[where] += 1
        parts = self._outside.get(stamp)
        if parts is None:
            if len(self._outside) >= self.capacity:
                del self._outside[next(iter(self._outside))]
            parts = self._outside[stamp] = {}
        parts.setdefault(part, value)
        if len(parts) < len(self._wanted):
            return []
        del self._outside[stamp]
        follows = self._run and 0 < stamp - self._run[-1][0] <= self.window_ns
        self._run = [*self._run, (stamp, parts)] if follows else [(stamp, parts)]
        return self._jump(stamp, parts) if len(self._run) >= self.follow_after else []

    def _jump(self, stamp: int, parts: dict) -> list[Frame]:
        self.jumps.append((self.last_released, stamp))
        self.reset()
        self.last_released = stamp
        self.counts[JUMPED] += 1
        self.counts[COMPLETE] += 1
        return [Frame(stamp, parts, True, after_jump=True)]

    def _is_late(self, stamp: int) -> bool:
        return self.last_released is not None and stamp <= self.last_released

    def _make_room(self) -> list[Frame]:
        if len(self._open) < self.capacity:
            return []
        return self._release_through(min(self._open), EVICTED)

    def _release_through(self, stamp: int, reason: str) -> list[Frame]:
        released = []
        for s in sorted(x for x in self._open if x <= stamp):
            entry = self._open.pop(s)
            complete = len(entry.parts) == len(self._wanted)
            if complete:
                self.counts[COMPLETE] += 1
            else:
                self.counts[INCOMPLETE] += 1
                self.counts[SUPERSEDED if reason == COMPLETE else reason] += 1
            if complete or self.keep_incomplete:
                released.append(Frame(s, entry.parts, complete))
        self.last_released = stamp if self.last_released is None else max(self.last_released, stamp)
        self._run = []  # the frames inside the window go on: no run of outside frames continues across
        if self.window_ns is not None:
            for s in [s for s in self._open if s - self.last_released > self.window_ns]:
                del self._open[s]
                self.counts[AHEAD] += 1
        return released


WINDOW_FAULTS = {AHEAD: "stamp far ahead of the current frame", BEHIND: "stamp far behind the current frame"}


def offer_counted(assembler: FrameAssembler, stamp: int, part: Hashable, value: object,
                  drop: Callable[[str, str], None], topic: str) -> list[Frame]:
    """``assembler.offer(stamp, part, value)``; when that dropped a part as far ahead of or behind the window,
    ``drop(topic, WINDOW_FAULTS[...])`` once (ahead first)."""
    counts = assembler.counts
    ahead, behind = counts[AHEAD], counts[BEHIND]
    frames = assembler.offer(stamp, part, value)
    if counts[AHEAD] > ahead:
        drop(topic, WINDOW_FAULTS[AHEAD])
    elif counts[BEHIND] > behind:
        drop(topic, WINDOW_FAULTS[BEHIND])
    return frames
