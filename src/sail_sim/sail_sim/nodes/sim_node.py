"""sim_node (node ``sail_sim``): the sailing world of ``sail_sim.core`` on the ROS graph.

It translates messages only: the world is ``sail_sim.core.World``, the answers and the stepping
decisions are ``sail_sim.core.Answers``, ``Lockstep``, ``Pacing`` and ``RealtimeSchedule`` (what
frame 0 and lockstep wait for besides the answers: ``nodes.gates``), one frame's outputs ``FrameOutputs``,
the anchoring and reset services ``nodes.services``. Topics, parameters and the stepping rules:
``src/sail_sim/README.md``.
"""

from __future__ import annotations

import math
import sys
import time

from geometry_msgs.msg import Twist, TwistStamped
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from sail_common.clock import frame_stamp, stamp_ns
from sail_common.description import publish_world
from sail_common.faults import FaultCounter
from sail_common.hops import hop_log
from sail_common.params import declare
from sail_common.qos import COMMAND, stream_qos
from sail_common.runtime import run
from sail_common.wire import subscribe

from sail_sim.core import (
    Answers,
    Lockstep,
    RealtimeSchedule,
    World,
    compile_kernels,
    describe,
)
from sail_sim.core.answers import LATE, UNKNOWN
from sail_sim.nodes.diagnostics import SteppingDiagnostics, stepping_counts
from sail_sim.nodes.frame_outputs import FrameOutputs
from sail_sim.nodes.gates import CommandHold, Pacers, StartGate, StartSignals
from sail_sim.nodes.markers import CourseMarkers
from sail_sim.nodes.rivals import CommandTypeWatch, RivalWatch
from sail_sim.nodes.services import WorldServices
from sail_sim.nodes.sim_params import SPECS, SimParams, world_parts

# ~/input_faults key (after "<boat>/cmd_vel:") of each dropped answer
FAULTS = {LATE: "late answer (its frame was stepped)", UNKNOWN: "answer to a frame never published"}
TIMEOUT_FAULT = "no answer within lockstep_timeout"


def _world(p: SimParams) -> World:
    """The world the parameters describe; a refused parameter raises InvalidParameterValueException."""
    for name in ("lockstep_boats", "twist_boats", "hold_until_command"):
        unknown = sorted(set(getattr(p, name)) - set(p.boats) - {"*"})
        if unknown:
            raise InvalidParameterValueException(name, getattr(p, name), f"{name} {unknown} are not among boats "
                                                                         f"{p.boats}")
    config, course = world_parts(p)
    return World(config, course, p.boats, seed=p.seed)


def _subscribe_cmd(sim: SimNode, i: int, boat: str):
    """A boat's cmd_vel; a stamped one raw, read from its bytes (sail_common.wire)."""
    no_events = SubscriptionEventCallbacks(use_default_callbacks=False)
    if boat in sim.params.twist_boats:
        return sim.create_subscription(Twist, f"{boat}/cmd_vel", lambda m: sim._on_twist(i, m), COMMAND,
                                       event_callbacks=no_events)
    return subscribe(sim, TwistStamped, f"{boat}/cmd_vel", lambda m: sim._on_stamped(i, m), COMMAND,
                     sim.faults.drop, event_callbacks=no_events)


class SimNode(Node):
    """The world on the graph: per-frame outputs, cmd_vel answers in, anchoring and reset services."""

    def __init__(self, **kwargs):
        super().__init__("sail_sim", **kwargs)
        self.params = p = declare(self, SPECS, SimParams)
        self.world = _world(p)
        compile_kernels(self.world)  # before frame 0 and the realtime schedule: no frame waits for numba
        self._world_pub = publish_world(self, describe(self.world.config, self.world.course, p.boats))
        self.world_topic = self._world_pub.topic_name
        self.faults = FaultCounter(self)
        self.answers = Answers(len(p.boats), [p.boats.index(b) for b in p.lockstep], time.monotonic,
                               twist_boats=[p.boats.index(b) for b in p.twist_boats],
                               timeout_s=p.lockstep_timeout, first_timeout_s=p.lockstep_start_timeout)
        self.outputs = FrameOutputs(self, self.world, stream_qos(p.mode), p.publish_scans, p.publish_referee)
        self.rivals = RivalWatch(self, self.outputs.clock_pub, [b.odom_pub for b in self.outputs.boats])
        self._held = False  # lockstep: a frame is due but waits (another sim's clock, or a pacer behind)
        self._cmd_subs = [_subscribe_cmd(self, i, b) for i, b in enumerate(p.boats)]
        self.command_types = CommandTypeWatch(self, self._cmd_subs)
        # Frame 0 waits for the lockstep boats (lockstep) or every boat (realtime), then the world for the first
        # command of each boat it holds for.
        self.start_gate = StartGate(self, self.answers.awaited if p.mode == "lockstep" else range(len(p.boats)),
                                    p.lockstep_start_timeout if p.mode == "lockstep" else p.realtime_start_timeout,
                                    StartSignals(self, p.lockstep_start_after))
        self.hold = CommandHold(self, p.boats, p.hold_until_command)
        self.pacers = Pacers(self, p.lockstep_paced_by, p.frame_rate_hz, p.lockstep_timeout, stream_qos(p.mode),
                             self._resume, self.faults.summary)
        self.world_services = WorldServices(self, self.world, p.boats)
        self._diagnostics = SteppingDiagnostics(self, p.mode)
        self.frames_published = 0
        self.hops = hop_log(self.get_fully_qualified_name())
        self._stamp_ns = 0  # the newest published frame's stamp
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # Both exist in either mode (the other mode's counts stay 0); the schedule starts before its timer.
        self.lockstep = Lockstep(self.answers, p.lockstep_start_timeout, time.monotonic)
        self.schedule = RealtimeSchedule(p.frame_rate_hz, time.monotonic)
        if p.mode == "realtime":
            self.create_timer(1.0 / p.frame_rate_hz, self._on_realtime_tick, clock=steady)
        else:
            self.create_timer(min(0.05, p.lockstep_timeout / 4.0), self._on_lockstep_check, clock=steady)
        self.markers = CourseMarkers(self, self.world)
        self.create_timer(1.0 / p.markers_rate_hz, self.markers.refresh, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self.get_logger().info(
            f"{p.mode} world with boats {p.boats}, wind {p.true_wind_speed_mps} m/s from {p.true_wind_from_deg} deg"
            + (f", lockstep on {p.lockstep}" if p.mode == "lockstep" else ""))

    @property
    def lockstep_timeouts(self) -> int:
        """Frames stepped after lockstep_timeout without every lockstep boat's answer."""
        return self.lockstep.timeouts

    # --- inputs --------------------------------------------------------------------------

    def _finite(self, i: int, yaw_rate: float) -> bool:
        if math.isfinite(yaw_rate):
            return True
        self.faults.drop(f"{self.params.boats[i]}/cmd_vel", "non-finite angular.z")  # no answer: its frame waits
        return False

    def _on_stamped(self, i: int, msg: TwistStamped) -> None:
        if self._finite(i, msg.twist.angular.z):
            stamp = stamp_ns(msg.header.stamp)
            self.hops.mark(stamp, f"answer:{self.params.boats[i]}")
            self._take(i, *self.answers.offer(i, stamp, msg.twist.angular.z))

    def _on_twist(self, i: int, msg: Twist) -> None:
        if self._finite(i, msg.angular.z):
            self._take(i, *self.answers.offer_twist(i, msg.angular.z))

    def _take(self, i: int, outcome: str, completed: list) -> None:
        if outcome in FAULTS:
            self.faults.drop(f"{self.params.boats[i]}/cmd_vel", FAULTS[outcome])
            return
        if self.hold.commanded(i):
            self._release()
        for _ in completed:  # lockstep: every lockstep boat has answered the newest frame
            self._step()

    def _release(self) -> None:
        """Nothing holds the world at frame 0 any more: lockstep steps the frame held, realtime starts its
        schedule (once frame 0 is out)."""
        if self.params.mode == "lockstep":
            self._resume()
        elif self.frames_published:
            self.schedule = RealtimeSchedule(self.params.frame_rate_hz, time.monotonic)

    # --- stepping ------------------------------------------------------------------------

    def _on_realtime_tick(self) -> None:
        if not self.frames_published:
            if self.start_gate.open("realtime"):
                self._publish(None)
                if self.hold:
                    self.hold.say("realtime")
                else:
                    self._release()
            return
        if self.hold:
            return  # frame 0 is out; the world waits for the first command of each boat it holds for
        given_up = self.schedule.given_up_frames
        for _ in range(self.schedule.due(self.world.frame)):
            self._step()
        self.faults.summary.add("realtime: frame given up (the sim fell behind)",
                                self.schedule.given_up_frames - given_up)

    def _on_lockstep_check(self) -> None:
        if not self.lockstep.started:
            if self.start_gate.open("lockstep"):
                self.lockstep.start_due([])
                self._publish(None)
            return
        self._resume()
        for frame in self.lockstep.timed_out():
            missing = [self.params.boats[i] for i in frame.missing(self.answers.awaited)]
            for boat in missing:
                self.faults.count(f"{boat}/cmd_vel", TIMEOUT_FAULT, None)
            waited = self.params.lockstep_start_timeout if self.world.frame == 0 else self.params.lockstep_timeout
            self.faults.summary.add(f"lockstep: no answer from {missing} within {waited} s; going on with their last "
                                    f"commands")
            self._step()

    def _step(self) -> None:
        if self._hold():
            self._held = True  # the lockstep check or a pacer's progress steps it once nothing holds it
            return
        self.answers.close(self._stamp_ns)
        self._publish(self.world.step(self.answers.commands))  # the commands are finite: the callbacks check

    def _hold(self) -> bool:
        """Whether the frame due waits: a boat held for has not commanded yet; lockstep: another sim publishes the
        clock too, or a pacer is behind."""
        return bool(self.hold) or self.params.mode == "lockstep" and (
            self.rivals.two_clocks or not self.pacers.may_publish(self.world.frame + 1))

    def _resume(self) -> None:
        if self._held:
            self._held = False
            self._step()

    def _publish(self, result) -> None:
        stamp = frame_stamp(self.world.frame, self.params.frame_rate_hz)
        self._stamp_ns = stamp_ns(stamp)
        self.answers.open(self._stamp_ns)  # before publishing: no answer can come before its frame is open
        self.hops.mark(self._stamp_ns, "publish")
        self.outputs.publish(stamp, result)
        self.hops.mark(self._stamp_ns, "published")
        self.frames_published += 1
        self.get_logger().debug(f"frame {self.world.frame} published, stamp {self._stamp_ns} ns")

    # --- reports -------------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        counts = stepping_counts(self.world.frame, self.lockstep.timeouts, self.pacers.timeouts,
                                 self.schedule.late_frames, self.schedule.given_up_frames, self.answers,
                                 self.params.boats)
        self._diagnostics.publish(counts, self.rivals.check(), self.command_types.check(),
                                  frame_stamp(self.world.frame, self.params.frame_rate_hz))


def unready_boats(sim: SimNode) -> list[str]:
    """The boats frame 0 waits for that lack something for it (``StartGate.missing``)."""
    return [sim.params.boats[b] for b in sim.start_gate.boats if sim.start_gate.missing(b)]


def main(args=None):
    sys.exit(run(SimNode, args))


if __name__ == "__main__":
    main()
