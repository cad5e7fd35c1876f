"""The yaw rate of a stream of headings: the unwrapped change over a short window, divided by its duration."""

from __future__ import annotations

from collections import deque

from sail_boat.core.nmea import wrap_rad


class YawRateEstimator:
    """Yaw rate (rad/s, counter-clockwise) from stamped yaws, over the newest ``window_s``.

    The change between the oldest and the newest heading of the window, unwrapped across +-pi, over
    their time apart: at 10 Hz and 0.1 deg resolution one step alone would be 1 deg/s of noise, a
    0.5 s window a fifth of it (at a lag of a quarter second). A gap of more than ``max_gap_s``
    between two headings, or a stamp that does not advance, restarts the window.
    """

    def __init__(self, window_s: float = 0.5, max_gap_s: float = 1.0):
        if not (window_s > 0.0 and max_gap_s > 0.0):
            raise ValueError("window_s and max_gap_s must be > 0")
        self.window_s = window_s
        self.max_gap_s = max_gap_s
        self._samples: deque[tuple[float, float]] = deque()  # (stamp s, unwrapped yaw rad)

    def add(self, stamp_s: float, yaw_rad: float) -> float | None:
        """Take one heading; return the yaw rate over the window so far, None until two headings span it."""
        if self._samples:
            last_stamp, last_yaw = self._samples[-1]
            if not 0.0 < stamp_s - last_stamp <= self.max_gap_s:
                self._samples.clear()
            else:
                yaw_rad = last_yaw + wrap_rad(yaw_rad - last_yaw)
        self._samples.append((stamp_s, yaw_rad))
        while len(self._samples) > 2 and stamp_s - self._samples[1][0] >= self.window_s:
            self._samples.popleft()
        return self.rate()

    def rate(self) -> float | None:
        if len(self._samples) < 2:
            return None
        (t0, y0), (t1, y1) = self._samples[0], self._samples[-1]
        return (y1 - y0) / (t1 - t0)
