"""One log line per interval for warnings that repeat, with counts, instead of a line per event.

``Summary(every_s, clock, say)``: ``add(what, n)`` counts ``n`` events of kind ``what`` (a phrase that names
the event, e.g. ``dropped a message on robot2/cmd_vel: late answer (its frame was stepped)``). The first event
after ``every_s`` without a line is said at once, as its phrase; the events after it are said together once
``every_s`` has passed since that line, by ``add`` or by ``tick`` (a node calls it from a timer, so that the
last events of a burst are said too), in the order they first came, e.g. ``in the last 10 s: 453 x dropped a
message on robot2/cmd_vel: late answer (its frame was stepped); 12 x realtime: frame given up``. Pure: the
clock is injected and ``say`` takes each line.
"""

from __future__ import annotations

from collections.abc import Callable
import math

SUMMARY_EVERY_S = 10.0  # the nodes' interval between two lines of repeated warnings


class Summary:
    """Counts of events by kind since the last line, said at most once per ``every_s``."""

    def __init__(self, every_s: float, clock: Callable[[], float], say: Callable[[str], None]):
        self.every_s = every_s
        self._clock = clock
        self._say = say
        self._counts: dict[str, int] = {}
        self._since_s = math.nan  # when the first event counted came
        self._said_s = -math.inf  # when the last line was said

    @property
    def pending(self) -> dict[str, int]:
        """The events counted and not said yet, by kind."""
        return dict(self._counts)

    def add(self, what: str, n: int = 1) -> None:
        """Count ``n`` events of kind ``what``; say them now if ``every_s`` has passed since the last line."""
        if n <= 0:
            return
        if not self._counts:
            self._since_s = self._clock()
        self._counts[what] = self._counts.get(what, 0) + n
        self.tick()

    def tick(self) -> None:
        """Say the events counted if ``every_s`` has passed since the last line."""
        now = self._clock()
        if self._counts and now - self._said_s >= self.every_s:
            self._say(self.line(now))
            self._counts.clear()
            self._said_s = now

    def line(self, now: float) -> str:
        """The events counted as one line: each kind with its count (a single event by its phrase alone), and
        the seconds they came in unless they all came just now."""
        items = "; ".join(what if n == 1 else f"{n} x {what}" for what, n in self._counts.items())
        span_s = now - self._since_s
        return items if span_s < 1.0 else f"in the last {span_s:.0f} s: {items}"
