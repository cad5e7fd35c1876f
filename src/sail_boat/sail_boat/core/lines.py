"""Lines out of byte streams, and the pace at which a recorded log's lines are replayed.

``LineSplitter`` cuts a stream (a serial port) into lines at LF, a CR before it dropped; a line
longer than its limit is dropped whole, up to its LF, so a stream without line ends never grows
the buffer. ``LogClock`` gives each line of a recorded log its time in the log, from its sentences'
UTC times; ``ReplayPacer`` says when each line is due: at the pace of those times, or at once.
"""

from __future__ import annotations

import math

SECONDS_PER_DAY = 86_400.0


class LineSplitter:
    """Feeds bytes, returns the lines completed so far (None for each line dropped as too long)."""

    def __init__(self, max_line_bytes: int):
        self.max_line_bytes = max_line_bytes
        self._buffer = bytearray()
        self._discarding = False  # inside a line already dropped as too long, until its LF

    def feed(self, data: bytes) -> list[bytes | None]:
        lines: list[bytes | None] = []
        start = 0
        while True:
            end = data.find(b"\n", start)
            if end < 0:
                break
            lines.append(self._finish(data[start:end]))
            start = end + 1
        self._append(data[start:])
        return lines

    def _finish(self, tail: bytes) -> bytes | None:
        line = None if self._discarding else (bytes(self._buffer) + tail).removesuffix(b"\r")
        self._buffer.clear()
        self._discarding = False
        return None if line is None or len(line) > self.max_line_bytes else line

    def _append(self, rest: bytes) -> None:
        if self._discarding:
            return
        if len(self._buffer) + len(rest) > self.max_line_bytes + 1:  # + 1: room for the CR before the LF
            self._buffer.clear()
            self._discarding = True  # the line is too long already: drop it when its LF comes
            return
        self._buffer += rest


class LogClock:
    """The time of each line of a recorded log: seconds after its first timed line, by its sentences' UTC times.

    A line's time is as long after the first timed line as its UTC time of day is after that line's
    (midnight wrapping); a line without a time has the time of the line before it (0 before the first
    timed line). A time that goes back, or jumps ahead by more than ``max_gap_s`` (a log of several
    sessions), goes on from the line before instead.
    """

    def __init__(self, max_gap_s: float = 10.0):
        self.max_gap_s = max_gap_s
        self.time_s = 0.0  # the newest line's
        self._anchor: tuple[float, float] | None = None  # (log time, recorded time of day) of the newest restart

    def line(self, time_of_day_s: float | None) -> float:
        """The log time of the next line, recorded at ``time_of_day_s`` (None: untimed); call once per line, in
        the log's order."""
        if time_of_day_s is None:
            return self.time_s
        if self._anchor is None:
            self._anchor = (self.time_s, time_of_day_s)
            return self.time_s
        base, recorded = self._anchor
        elapsed = (time_of_day_s - recorded + SECONDS_PER_DAY / 2) % SECONDS_PER_DAY - SECONDS_PER_DAY / 2
        time_s = base + elapsed
        if time_s < self.time_s or time_s - self.time_s > self.max_gap_s:
            self._anchor = (self.time_s, time_of_day_s)
            time_s = self.time_s
        self.time_s = time_s
        return time_s


class ReplayPacer:
    """When each line of a recorded log is due, on the caller's clock (seconds, any origin).

    Paced, a line is due as long after the first line was read as its ``LogClock`` time, divided by ``rate``
    (2: twice as fast as recorded); unpaced, every line is due at once. Either way ``clock`` keeps the log's
    own time of the newest line.
    """

    def __init__(self, paced: bool, max_gap_s: float = 10.0, rate: float = 1.0):
        if not rate > 0.0:
            raise ValueError(f"rate must be positive, got {rate}")
        self.paced = paced
        self.rate = rate
        self.clock = LogClock(max_gap_s)
        self._start_s: float | None = None  # the caller's clock when the first line was read

    def due(self, time_of_day_s: float | None, now_s: float) -> float:
        """The clock time at which the next line of the log, recorded at ``time_of_day_s``, is due; call once
        per line, in the log's order (``now_s``: the clock when it was read)."""
        log_time_s = self.clock.line(time_of_day_s)
        if not self.paced:
            return -math.inf
        if self._start_s is None:
            self._start_s = now_s
        return self._start_s + log_time_s / self.rate
