"""The controllers' answers to the sim's frames, and the command each boat sails with.

A controller answers frame k with a command stamped with frame k's stamp. ``Answers`` collects
them with two ``sail_common.frames.FrameAssembler`` (``open_on_part=False``): one over the
*awaited* boats (lockstep: the sim steps a frame once every awaited boat answered it, or its
timeout ran out) and one over the other boats (their frames are closed when stepped). Frame k
is opened when it is published; every other stamp is not a frame of this sim.

Each answer has one outcome:

- ``ANSWER``: on time (its frame is published and not yet stepped); its command applies from
  the next step.
- ``LATE``: for a frame already stepped; ``UNKNOWN``: for a frame never published. Dropped,
  counted per boat.
- ``DUPLICATE``: a second answer of the boat to the newest frame before it is stepped: it
  replaces the first (a controller on a timer, as teleop_node, may answer one frame twice, and
  its newest word is the one that counts, its zero on shutdown too), counted per boat.
- ``COMMAND``: a plain Twist of a boat that has already answered the newest frame, or sent
  before the first frame: applied, but no answer (a Twist says nothing of the frame it
  answers, so it is taken for the newest frame's answer, once).

A frame stepped without a boat's answer counts as ``UNANSWERED`` for that boat. Only an answer to
a frame not yet stepped (or a Twist) changes a boat's command, so the command in force is each
boat's newest by stamp. Pure Python and numpy; the clock is injected.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from sail_common.frames import LATE as ASSEMBLER_LATE
from sail_common.frames import UNKNOWN as ASSEMBLER_UNKNOWN
from sail_common.frames import Frame, FrameAssembler

ANSWER = "answer"
COMMAND = "command"
LATE = "late"
UNKNOWN = "unknown"
DUPLICATE = "duplicate"
UNANSWERED = "unanswered"
DROPPED = (LATE, UNKNOWN)


class Answers:
    """Answers per frame and boat (boats by index), the per-boat counts, and the commands in force."""

    def __init__(self, n_boats: int, awaited: Sequence[int], clock: Callable[[], float], *,
                 twist_boats: Sequence[int] = (), timeout_s: float | None = None,
                 first_timeout_s: float | None = None):
        self.awaited = tuple(awaited)
        self.others = tuple(b for b in range(n_boats) if b not in self.awaited)
        self.twist_boats = frozenset(twist_boats)
        self._first_timeout_s = first_timeout_s
        self._awaited = self._assembler(self.awaited, clock, timeout_s)
        self._others = self._assembler(self.others, clock, None)
        self._awaited_set = frozenset(self.awaited)
        self.commands = np.zeros(n_boats)  # yaw rate (rad/s) each boat sails with from the next step
        self.newest: int | None = None  # stamp (ns) of the newest frame published
        self._answered: list[int | None] = [None] * n_boats  # stamp of each boat's last answer
        self.counts = {kind: np.zeros(n_boats, dtype=np.int64) for kind in (*DROPPED, DUPLICATE, UNANSWERED)}

    @staticmethod
    def _assembler(boats, clock, timeout_s) -> FrameAssembler | None:
        return FrameAssembler(boats, clock, timeout_s=timeout_s, open_on_part=False) if boats else None

    def open(self, stamp: int) -> None:
        """Frame ``stamp`` is published: it takes answers until it is stepped (or times out)."""
        first = self.newest is None
        self.newest = stamp
        if self._awaited is not None:
            self._awaited.open(stamp, self._first_timeout_s if first else None)
        if self._others is not None:
            self._others.open(stamp)

    def offer(self, boat: int, stamp: int, yaw_rate: float) -> tuple[str, list[Frame]]:
        """Boat ``boat``'s answer to frame ``stamp``: its outcome, and the awaited frames it completes."""
        if stamp == self._answered[boat] == self.newest:
            self.commands[boat] = yaw_rate
            self.counts[DUPLICATE][boat] += 1
            return DUPLICATE, []
        assembler = self._awaited if boat in self._awaited_set else self._others
        late, unknown = assembler.counts[ASSEMBLER_LATE], assembler.counts[ASSEMBLER_UNKNOWN]
        released = assembler.offer(stamp, boat, yaw_rate)
        for kind, before, name in ((LATE, late, ASSEMBLER_LATE), (UNKNOWN, unknown, ASSEMBLER_UNKNOWN)):
            if assembler.counts[name] > before:
                self.counts[kind][boat] += 1
                return kind, []
        self.commands[boat] = yaw_rate
        self._answered[boat] = stamp
        if assembler is self._others:
            return ANSWER, []  # a frame all other boats answered is closed early; it steps on schedule
        return ANSWER, self._count_unanswered(released, self.awaited)

    def offer_twist(self, boat: int, yaw_rate: float) -> tuple[str, list[Frame]]:
        """A plain Twist of boat ``boat``: the answer to the newest frame, if the boat has not answered it."""
        if self.newest is None or self._answered[boat] == self.newest:
            self.commands[boat] = yaw_rate
            return COMMAND, []
        return self.offer(boat, self.newest, yaw_rate)

    def poll(self) -> list[Frame]:
        """The awaited frames whose timeout has run out (each to be stepped without its missing boats)."""
        return self._count_unanswered(self._awaited.poll(), self.awaited) if self._awaited is not None else []

    def close(self, stamp: int) -> None:
        """Frame ``stamp`` is stepped: the other boats that have not answered it missed it."""
        if self._others is not None:
            self._count_unanswered(self._others.release_through(stamp), self.others)

    def _count_unanswered(self, frames: list[Frame], boats: tuple[int, ...]) -> list[Frame]:
        for frame in frames:
            for boat in frame.missing(boats):
                self.counts[UNANSWERED][boat] += 1
        return frames
