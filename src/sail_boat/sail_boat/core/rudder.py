"""The rudder: a commanded yaw rate to a rudder angle, by a PI controller on the measured yaw rate.

Angles follow REP-103: the rudder angle is the blade's rotation about the boat's z axis (up),
positive counter-clockwise seen from above, which moves the trailing edge to starboard and turns
a boat under way to starboard (clockwise). So the turning effort u (positive: counter-clockwise,
like the yaw rate)

    u = kff * r_cmd + kp * (r_cmd - r_meas) + ki * integral of (r_cmd - r_meas) dt

gives the rudder angle -u, limited to +-``max_angle_rad`` and slewed at most ``max_rate_radps``
(the servo's speed). The feedforward alone steers while the measurement is stale (older than
``measurement_timeout_s``; the integral is cleared then). The integral stops growing while the
angle is at its limit in the direction it would push (anti-windup) and is bounded to the angle
range. Without a command for ``command_timeout_s`` (or before the first) the rudder goes back to
the centre at the slew rate and stays there, as an autopilot does when it loses its helm.

Time comes from the injected ``clock`` (seconds, monotonic): arrival times, not message stamps.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math

MODES = ("centred", "closed loop", "open loop")  # no command / PI on the measurement / feedforward only


@dataclass(frozen=True)
class RudderConfig:
    kff_rad_per_radps: float = 1.0
    kp_rad_per_radps: float = 0.5
    ki_rad_per_rad: float = 0.5
    max_angle_rad: float = math.radians(35.0)
    max_rate_radps: float = math.radians(60.0)
    command_timeout_s: float = 1.0
    measurement_timeout_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("kff_rad_per_radps", "kp_rad_per_radps", "ki_rad_per_rad"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {getattr(self, name)}")
        for name in ("max_angle_rad", "max_rate_radps", "command_timeout_s", "measurement_timeout_s"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class RudderOutput:
    angle_rad: float
    mode: str  # one of MODES
    target_rad: float  # what the controller asks for before the slew limit


class RudderController:
    """Call ``command`` and ``measure`` as messages arrive and ``update`` at the servo's rate."""

    def __init__(self, config: RudderConfig, clock: Callable[[], float]):
        self.config = config
        self._clock = clock
        self._command: tuple[float, float] | None = None  # (arrival s, yaw rate rad/s)
        self._measured: tuple[float, float] | None = None
        self._integral_rad = 0.0  # ki times the integral of the error: its share of the effort
        self._angle_rad = 0.0
        self._last_update_s: float | None = None

    @property
    def angle_rad(self) -> float:
        return self._angle_rad

    def command(self, yaw_rate_radps: float) -> None:
        if not math.isfinite(yaw_rate_radps):
            raise ValueError(f"a commanded yaw rate must be finite, got {yaw_rate_radps}")
        self._command = (self._clock(), yaw_rate_radps)

    def measure(self, yaw_rate_radps: float) -> None:
        if not math.isfinite(yaw_rate_radps):
            raise ValueError(f"a measured yaw rate must be finite, got {yaw_rate_radps}")
        self._measured = (self._clock(), yaw_rate_radps)

    def update(self) -> RudderOutput:
        """The rudder angle now: the controller's target, limited, then slewed from the last angle."""
        now = self._clock()
        dt = 0.0 if self._last_update_s is None else max(0.0, now - self._last_update_s)
        self._last_update_s = now
        mode, target = self._target(now, dt)
        step = self.config.max_rate_radps * dt
        self._angle_rad += min(max(target - self._angle_rad, -step), step)
        return RudderOutput(self._angle_rad, mode, target)

    def _target(self, now: float, dt: float) -> tuple[str, float]:
        c = self.config
        if self._command is None or now - self._command[0] > c.command_timeout_s:
            self._integral_rad = 0.0
            return "centred", 0.0
        r_cmd = self._command[1]
        if self._measured is None or now - self._measured[0] > c.measurement_timeout_s:
            self._integral_rad = 0.0
            return "open loop", _clamp(-c.kff_rad_per_radps * r_cmd, c.max_angle_rad)
        error = r_cmd - self._measured[1]
        effort = c.kff_rad_per_radps * r_cmd + c.kp_rad_per_radps * error
        integral = _clamp(self._integral_rad + c.ki_rad_per_rad * error * dt, c.max_angle_rad)
        saturated = abs(effort + self._integral_rad) >= c.max_angle_rad
        if not saturated or abs(effort + integral) < abs(effort + self._integral_rad):
            self._integral_rad = integral  # integrate unless it would push further into the limit
        return "closed loop", _clamp(-(effort + self._integral_rad), c.max_angle_rad)


def _clamp(value: float, limit: float) -> float:
    return min(max(value, -limit), limit)
