"""The rudder's controller on an injected clock: sign, step responses on a simulated boat, the angle and slew
limits, anti-windup, and the failsafe centring when commands stop."""

from __future__ import annotations

import math

import pytest
from sail_boat.core.rudder import RudderConfig, RudderController

DT_S = 0.05  # 20 Hz, the node's default rate
CONFIG = RudderConfig()  # max 35 deg, 60 deg/s, timeouts 1 s


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class Boat:
    """First-order yaw dynamics: the yaw rate tends to -gain * rudder angle with time constant tau."""

    def __init__(self, gain_per_s: float = 0.8, tau_s: float = 0.6):
        self.gain, self.tau, self.yaw_rate = gain_per_s, tau_s, 0.0
        self.history: list[float] = []

    def step(self, angle_rad: float, dt_s: float) -> float:
        self.yaw_rate += (-self.gain * angle_rad - self.yaw_rate) * dt_s / self.tau
        self.history.append(self.yaw_rate)
        return self.yaw_rate


def rig(config: RudderConfig = CONFIG):
    clock = FakeClock()
    return clock, RudderController(config, clock)


def run(clock, controller, seconds: float, command: float | None, boat: Boat | None = None) -> list:
    """Step the clock by DT_S for ``seconds``, commanding ``command`` (None: nothing) and measuring ``boat``."""
    outputs = []
    for _ in range(round(seconds / DT_S)):
        clock.t += DT_S
        if command is not None:
            controller.command(command)
        out = controller.update()
        if boat is not None:
            controller.measure(boat.step(out.angle_rad, DT_S))
        outputs.append(out)
    return outputs


def test_centred_before_any_command_and_a_port_turn_is_a_negative_angle():
    clock, controller = rig()
    assert controller.update().angle_rad == 0.0 and controller.update().mode == "centred"
    out = run(clock, controller, 1.0, 0.2)[-1]
    assert out.mode == "open loop" and out.angle_rad == pytest.approx(-0.2)  # feedforward only: -kff * r


def test_step_response_settles_on_the_command_without_steady_error():
    clock, controller = rig()
    boat = Boat(gain_per_s=0.8)  # the feedforward alone (kff 1) would give 0.8 of the command
    outputs = run(clock, controller, 20.0, 0.2, boat)
    assert {o.mode for o in outputs[1:]} == {"closed loop"}
    assert boat.yaw_rate == pytest.approx(0.2, abs=1e-3)
    assert outputs[-1].angle_rad == pytest.approx(-0.2 / 0.8, abs=2e-3)
    rates = boat.history
    settled = next(k for k in range(len(rates)) if all(abs(r - 0.2) < 0.01 for r in rates[k:]))
    assert settled * DT_S < 3.0  # within 5 % of the step in under 3 s (1.35 s with the default gains)
    assert max(rates) < 0.2 * 1.05  # overshoot under 5 %


def test_a_step_down_and_back_tracks_both_ways():
    clock, controller = rig()
    boat = Boat(gain_per_s=1.5)  # a livelier boat than the feedforward expects
    run(clock, controller, 15.0, -0.3, boat)
    assert boat.yaw_rate == pytest.approx(-0.3, abs=2e-3)
    run(clock, controller, 15.0, 0.1, boat)
    assert boat.yaw_rate == pytest.approx(0.1, abs=2e-3)


def test_the_angle_never_passes_its_limit_nor_moves_faster_than_the_servo():
    clock, controller = rig()
    outputs = run(clock, controller, 3.0, 5.0, Boat(gain_per_s=0.1))  # more than the rudder can give
    angles = [0.0] + [o.angle_rad for o in outputs]
    assert min(angles) == pytest.approx(-CONFIG.max_angle_rad) and max(angles) <= 0.0
    steps = [abs(b - a) for a, b in zip(angles, angles[1:], strict=False)]
    assert max(steps) <= CONFIG.max_rate_radps * DT_S + 1e-12
    assert steps[0] == 0.0  # the first update has no time before it to move in
    assert steps[1] == pytest.approx(CONFIG.max_rate_radps * DT_S)  # then it slews at full speed


def test_anti_windup_a_long_saturation_does_not_hold_the_rudder_over():
    clock, controller = rig()
    boat = Boat(gain_per_s=0.1)
    run(clock, controller, 30.0, 1.0, boat)  # 30 s hard over, far from the command
    assert controller.angle_rad == pytest.approx(-CONFIG.max_angle_rad)
    assert abs(controller._integral_rad) <= CONFIG.max_angle_rad
    outputs = run(clock, controller, 2.0, -0.05, boat)
    crossed = next(k for k, o in enumerate(outputs) if o.angle_rad > 0.0)
    slew_s = CONFIG.max_angle_rad / CONFIG.max_rate_radps
    assert crossed * DT_S < slew_s + 0.5  # back through the centre about as fast as the servo can go


def test_failsafe_centres_the_rudder_after_the_command_timeout_and_holds_it():
    clock, controller = rig()
    run(clock, controller, 1.0, 0.4)
    assert controller.angle_rad == pytest.approx(-0.4)
    last_command = clock.t
    clock.t = last_command + CONFIG.command_timeout_s  # exactly at the timeout: still steering
    assert controller.update().mode == "open loop"
    clock.t += 1e-6
    out = controller.update()
    assert (out.mode, out.target_rad) == ("centred", 0.0)
    outputs = run(clock, controller, 1.0, None)
    angles = [o.angle_rad for o in outputs]
    back = next(k for k, a in enumerate(angles) if a == 0.0)
    assert back * DT_S == pytest.approx(0.4 / CONFIG.max_rate_radps, abs=DT_S)  # slewed back at the servo's rate
    assert angles[back:] == [0.0] * (len(angles) - back)  # and held there
    assert run(clock, controller, 0.1, 0.1)[-1].mode == "open loop"  # a new command steers again


def test_a_stale_measurement_falls_back_to_the_feedforward_and_clears_the_integral():
    clock, controller = rig()
    boat = Boat(gain_per_s=0.5)
    run(clock, controller, 10.0, 0.2, boat)
    assert controller._integral_rad != 0.0
    outputs = run(clock, controller, 2.0, 0.2)  # commands go on, measurements stop
    assert outputs[int(CONFIG.measurement_timeout_s / DT_S) - 2].mode == "closed loop"
    assert outputs[-1].mode == "open loop" and controller._integral_rad == 0.0
    assert outputs[-1].angle_rad == pytest.approx(-0.2)


def test_bad_values_are_refused():
    clock, controller = rig()
    with pytest.raises(ValueError, match="finite"):
        controller.command(math.nan)
    with pytest.raises(ValueError, match="finite"):
        controller.measure(math.inf)
    for bad in ({"kp_rad_per_radps": -1.0}, {"max_angle_rad": 0.0}, {"command_timeout_s": math.inf}):
        with pytest.raises(ValueError):
            RudderConfig(**bad)
