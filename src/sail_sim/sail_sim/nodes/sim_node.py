"""sim_node (node ``sail_sim``): the sailing world of ``sail_sim.core`` on the ROS graph.

Per boat in ``boats`` (relative names, so a namespace applies): publishes ``<boat>/odom``
(nav_msgs/Odometry, pose in ``map``, twist in ``<boat>/base_link``, ``twist.angular.z`` the
yaw rate applied during the last frame), ``<boat>/apparent_wind`` (Vector3Stamped),
``<boat>/scan/target`` and ``<boat>/scan/boundary`` (LaserScan, 360 rays, +inf misses),
``<boat>/reward`` (Float32, every frame; 0 at frame 0 and after nothing has been sailed),
``<boat>/event`` (String, on events only: ``target_reached:<target>``, ``round_complete``,
``boundary_contact``, ``stall``); serves ``<boat>/set_anchored`` (std_srvs/SetBool) and
subscribes ``<boat>/cmd_vel`` (Twist, COMMAND QoS; ``angular.z`` is the yaw rate).
World: ``/clock`` (from the frame count), ``wind`` (true wind in map), ``course/markers``
(MarkerArray, latched, refreshed at ``markers_rate_hz`` of wall time), ``~/reset``
(std_srvs/Trigger: every boat back to its start; the clock goes on), ``~/input_faults``, and
``/diagnostics`` (diagnostic_msgs/DiagnosticArray, once a second of wall time: the stepping
counts below, WARN while they grow).

All outputs of frame k carry ``frame_stamp(k)``. Per-frame streams use ``stream_qos(mode)``.

Stepping (``mode``): ``realtime`` steps on a 40 Hz steady wall timer with the latest
commands; frame k is due k/40 s after frame 0, and a tick that comes late steps every frame
due by then (at most 8 at once, counting the late ones; beyond that the rest is given up
and counted), so sim time keeps to wall time; a frame stepped before a boat sent a valid cmd_vel
after the previous frame is counted as unanswered for that boat (its controller missed the
frame's deadline). ``lockstep`` publishes frame k, then steps as soon as every boat in
``lockstep_boats`` (``['*']``, the default, = all boats) has sent one cmd_vel after it (one
step per completed answer set, from the callback that completes it); a steady-clock timer steps anyway after
``lockstep_timeout`` s, logging (throttled) and counting on ``~/input_faults`` the boats
that did not answer. Service requests apply to the world at once, hence before the next
step. A non-finite ``angular.z`` is dropped and counted, and it does not answer the frame
(a Twist carries no stamp: were it taken for the boat's answer, the real answer would be taken
for the next frame's, and the boat would stay a frame late); the last valid command holds.
Lockstep publishes frame 0 once every lockstep boat's cmd_vel has a publisher and each of
its per-frame outputs (odom, apparent_wind, both scans, reward) a matched subscription (so
frame 0 is not published into a graph still matching, and lost), or after
``lockstep_start_timeout`` s without (with a warning), so a missing node never hangs the
start; the answers to frame 0 may take as long (a graph of many processes may still be
matching its services), since a frame stepped without an answer would leave a late
controller one frame behind for good.
"""

from __future__ import annotations

import array
from dataclasses import dataclass
import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Twist, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sail_common.clock import frame_stamp
from sail_common.faults import FaultCounter
from sail_common.params import ParamSpec, declare
from sail_common.qos import COMMAND, LATCHED, STEPPING_MODES, stream_qos
from sail_common.runtime import run
from sensor_msgs.msg import LaserScan
from std_msgs.msg import ColorRGBA, Float32, String
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import Marker, MarkerArray

from sail_sim.core import Course, CourseError, World, WorldConfig, default_course

_D = WorldConfig()
RANGE_MAX_M = 1.0e6  # LaserScan.range_max: finite and beyond any course
MAX_CATCH_UP_FRAMES = 8  # realtime: at most 0.2 s of frames stepped at once after a stall
ALL_BOATS = "*"


def _names_ok(value: list) -> str | None:
    if any(not n or not n.replace("_", "a").isalnum() or n[0].isdigit() for n in value):
        return f"boat names must be non-empty ROS name tokens, got {value}"
    if len(set(value)) != len(value):
        return f"boat names must be unique, got {value}"
    return None


SPECS = [
    ParamSpec("boats", ["teacher", "robot1", "robot2"], "names of the boats, each under /<boat>/",
              read_only=True, check=lambda v: _names_ok(v) or (None if v else "boats must not be empty")),
    ParamSpec("mode", "realtime", "stepping mode", choices=STEPPING_MODES, read_only=True),
    ParamSpec("lockstep_boats", [ALL_BOATS], f"boats the lockstep waits for; [{ALL_BOATS!r}] = all boats",
              read_only=True, check=lambda v: None if v == [ALL_BOATS] else _names_ok(v)),
    ParamSpec("lockstep_timeout", 1.0, "wall time (s) lockstep waits for answers before it steps anyway",
              low=0.001, high=3600.0, read_only=True),
    ParamSpec("lockstep_start_timeout", 30.0, "wall time (s) lockstep waits for the answers to frame 0, while "
              "a graph of many processes is still discovering itself; a frame stepped without an answer "
              "leaves a late controller one frame behind (Twist carries no stamp)", low=0.001, high=3600.0,
              read_only=True),
    ParamSpec("course_file", "", "YAML course file; '' = the default course", read_only=True),
    ParamSpec("seed", 0, "seed of the wind variation", low=0, high=2**31 - 1, read_only=True),
    ParamSpec("frame_rate_hz", _D.frame_rate_hz, "frames per second of sim time", low=1.0, high=1000.0,
              read_only=True),
    ParamSpec("true_wind_speed_mps", _D.true_wind_speed_mps, "true wind speed (m/s)", low=0.0, high=50.0,
              read_only=True),
    ParamSpec("true_wind_from_deg", _D.true_wind_from_deg,
              "direction the true wind blows FROM, CCW from east (deg; 22.5 = ENE)", low=-360.0, high=360.0,
              read_only=True),
    ParamSpec("max_turn_deg_per_frame", _D.max_turn_deg_per_frame, "largest heading change per frame (deg)",
              low=0.01, high=45.0, read_only=True),
    ParamSpec("contact_resets_to_start", _D.contact_resets_to_start,
              "on boundary contact put the boat back to its start (else it stays just inside)", read_only=True),
    ParamSpec("dead_zone_half_angle_deg", _D.dead_zone_half_angle_deg,
              "half-angle of the dead zone around the wind-from direction (deg)", low=0.0, high=180.0,
              read_only=True),
    ParamSpec("stall_speed_mps", _D.stall_speed_mps, "below this speed in the dead zone a boat has stalled (m/s)",
              low=0.0, high=50.0, read_only=True),
    ParamSpec("wind_shift_std_deg", _D.wind_shift_std_deg, "std of seeded wind shifts (deg); 0 = off",
              low=0.0, high=90.0, read_only=True),
    ParamSpec("wind_gust_std_fraction", _D.wind_gust_std_fraction,
              "std of seeded gusts as a fraction of the wind speed; 0 = off", low=0.0, high=1.0, read_only=True),
    ParamSpec("markers_rate_hz", 5.0, "wall-clock rate of /course/markers updates", low=0.1, high=100.0,
              read_only=True),
]


@dataclass(frozen=True)
class SimParams:
    """The node's parameters (see SPECS for descriptions and ranges)."""

    boats: list
    mode: str
    lockstep_boats: list
    lockstep_timeout: float
    lockstep_start_timeout: float
    course_file: str
    seed: int
    frame_rate_hz: float
    true_wind_speed_mps: float
    true_wind_from_deg: float
    max_turn_deg_per_frame: float
    contact_resets_to_start: bool
    dead_zone_half_angle_deg: float
    stall_speed_mps: float
    wind_shift_std_deg: float
    wind_gust_std_fraction: float
    markers_rate_hz: float

    def world_config(self) -> WorldConfig:
        """The WorldConfig these parameters select (the rest at its defaults)."""
        return WorldConfig(
            frame_rate_hz=self.frame_rate_hz, true_wind_speed_mps=self.true_wind_speed_mps,
            true_wind_from_deg=self.true_wind_from_deg, max_turn_deg_per_frame=self.max_turn_deg_per_frame,
            contact_resets_to_start=self.contact_resets_to_start,
            dead_zone_half_angle_deg=self.dead_zone_half_angle_deg, stall_speed_mps=self.stall_speed_mps,
            wind_shift_std_deg=self.wind_shift_std_deg, wind_gust_std_fraction=self.wind_gust_std_fraction,
            seed=self.seed)


def _scan(frame_id: str) -> LaserScan:
    msg = LaserScan()
    msg.header.frame_id = frame_id
    msg.angle_min = 0.0
    msg.angle_increment = math.radians(1.0)
    msg.angle_max = math.radians(359.0)
    msg.range_min = 0.0
    msg.range_max = RANGE_MAX_M
    return msg


def _stream_publisher(node: Node, kind, topic: str, qos):
    """A per-frame publisher without rclpy's default QoS-event handlers: each would add a waitable
    to every executor wait, which costs the lockstep loop more than the warnings are worth here
    (a subscriber with an incompatible QoS still gets its own warning)."""
    return node.create_publisher(kind, topic, qos,
                                 event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))


class _BoatIO:
    """One boat's publishers and reusable messages."""

    def __init__(self, node: SimNode, boat: str, qos):
        self.name = boat
        self.odom_pub = _stream_publisher(node, Odometry, f"{boat}/odom", qos)
        self.wind_pub = _stream_publisher(node, Vector3Stamped, f"{boat}/apparent_wind", qos)
        self.target_pub = _stream_publisher(node, LaserScan, f"{boat}/scan/target", qos)
        self.boundary_pub = _stream_publisher(node, LaserScan, f"{boat}/scan/boundary", qos)
        self.reward_pub = _stream_publisher(node, Float32, f"{boat}/reward", qos)
        self.event_pub = _stream_publisher(node, String, f"{boat}/event", qos)
        base = f"{boat}/base_link"
        self.odom = Odometry()
        self.odom.header.frame_id = "map"
        self.odom.child_frame_id = base
        self.wind = Vector3Stamped()
        self.wind.header.frame_id = base
        self.target = _scan(base)
        self.boundary = _scan(base)
        self.reward = Float32()


class SimNode(Node):
    """The world: wind, boats, course, range sensors, rewards (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("sail_sim", **kwargs)
        self.params = p = declare(self, SPECS, SimParams)
        lockstep = p.boats if p.lockstep_boats == [ALL_BOATS] else p.lockstep_boats
        unknown = sorted(set(lockstep) - set(p.boats))
        if unknown:
            raise_invalid("lockstep_boats", p.lockstep_boats, f"lockstep_boats {unknown} are not among boats {p.boats}")
        try:
            course = Course.from_yaml(p.course_file) if p.course_file else default_course()
        except CourseError as exc:
            raise_invalid("course_file", p.course_file, str(exc))
        self.world = World(p.world_config(), course, p.boats, seed=p.seed)
        self.faults = FaultCounter(self)
        qos = stream_qos(p.mode)
        self._rate = p.frame_rate_hz
        self._boats = [_BoatIO(self, b, qos) for b in p.boats]
        self._cmd = np.zeros(len(p.boats))
        self._last_reward = np.zeros(len(p.boats))
        self._last_events: list[list[str]] = [[] for _ in p.boats]
        self._clock_pub = _stream_publisher(self, ClockMsg, "/clock", qos)
        self._true_wind_pub = _stream_publisher(self, Vector3Stamped, "wind", qos)
        self._markers_pub = self.create_publisher(MarkerArray, "course/markers", LATCHED)
        self._clock_msg = ClockMsg()
        self._true_wind_msg = Vector3Stamped()
        self._true_wind_msg.header.frame_id = "map"
        for i, b in enumerate(p.boats):
            self.create_subscription(Twist, f"{b}/cmd_vel", lambda m, i=i: self._on_cmd(i, m), COMMAND,
                                     event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
            self.create_service(SetBool, f"{b}/set_anchored", lambda req, res, i=i: self._on_anchor(i, req, res))
        self.create_service(Trigger, "~/reset", self._on_reset)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._lockstep_index = [p.boats.index(b) for b in lockstep]
        self._pending: set[int] = set()
        self._started = False
        self._start_deadline = time.monotonic() + p.lockstep_start_timeout
        self._deadline = math.inf
        self.lockstep_timeouts = 0
        self.frames_published = 0
        self.realtime_late_frames = 0  # realtime: frames stepped more than a frame period behind schedule
        self.realtime_dropped_frames = 0  # realtime: frames given up after falling too far behind
        self.unanswered_frames = np.zeros(len(p.boats), dtype=np.int64)  # realtime: stepped without a new cmd_vel
        self._answered = np.zeros(len(p.boats), dtype=bool)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._reported_misses = 0  # the sum of the miss counts in the last /diagnostics report
        if p.mode == "realtime":
            # Frame k is due k frame periods after this; taken before the timer starts, so a tick on time
            # finds exactly its frame due (taken after, every tick would find the previous one).
            self._realtime_start = time.monotonic()
            self.create_timer(1.0 / p.frame_rate_hz, self._on_realtime_tick, clock=self._steady)
            self._publish_frame()
        else:
            self.create_timer(min(0.05, p.lockstep_timeout / 4.0), self._on_lockstep_check, clock=self._steady)
        self.create_timer(1.0 / p.markers_rate_hz, self._publish_markers, clock=self._steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=self._steady)
        self._publish_markers()
        self.get_logger().info(
            f"{p.mode} world with boats {p.boats}, wind {p.true_wind_speed_mps} m/s from {p.true_wind_from_deg} deg"
            + (f", lockstep on {lockstep}" if p.mode == "lockstep" else ""))

    # --- inputs --------------------------------------------------------------------------

    def _on_cmd(self, i: int, msg: Twist) -> None:
        rate = msg.angular.z
        if not math.isfinite(rate):
            # Not an answer: the boat's controller may still answer this frame, and a Twist has no stamp,
            # so taking this for its answer would take the real one for the next frame's.
            self.faults.drop(f"{self.params.boats[i]}/cmd_vel", "non-finite angular.z")
            return
        self._cmd[i] = rate
        self._answered[i] = True
        if self._pending:
            self._pending.discard(i)
            if not self._pending:
                self._advance()

    def _on_anchor(self, i: int, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self.world.set_anchored(i, bool(request.data))
        response.success = True
        response.message = f"{self.params.boats[i]} {'anchored' if request.data else 'released'}"
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.world.reset_boats(np.ones(self.world.n_boats, dtype=bool))
        response.success = True
        response.message = f"every boat back to its start at frame {self.world.frame}"
        return response

    # --- stepping ------------------------------------------------------------------------

    def _on_realtime_tick(self) -> None:
        # A timer that fires late does not fire twice: step every frame that is due by now, so sim time
        # keeps to wall time; after a stall of more than MAX_CATCH_UP_FRAMES the rest is given up.
        period = 1.0 / self.params.frame_rate_hz
        due = int((time.monotonic() - self._realtime_start) / period)
        behind = due - self.world.frame
        if behind > MAX_CATCH_UP_FRAMES:
            self.realtime_dropped_frames += behind - MAX_CATCH_UP_FRAMES
            self._realtime_start += (behind - MAX_CATCH_UP_FRAMES) * period
            self.get_logger().warning(f"realtime: {behind} frames behind; gave up {behind - MAX_CATCH_UP_FRAMES} "
                                      f"({self.realtime_dropped_frames} so far)", throttle_duration_sec=2.0)
            behind = MAX_CATCH_UP_FRAMES
        if behind > 1:
            self.realtime_late_frames += behind - 1
        for _ in range(max(behind, 0)):
            self.unanswered_frames += ~self._answered
            self._answered[:] = False
            self._step_and_publish()

    def _unready_boats(self) -> list[str]:
        """Lockstep boats whose controller or listeners are not matched yet (frame 0 would be lost)."""
        unready = []
        for i in self._lockstep_index:
            io = self._boats[i]
            outputs = (io.odom_pub, io.wind_pub, io.target_pub, io.boundary_pub, io.reward_pub)
            if (self.count_publishers(self._topic(i, "cmd_vel")) == 0
                    or any(pub.get_subscription_count() == 0 for pub in outputs)):
                unready.append(self.params.boats[i])
        return unready

    def _on_lockstep_check(self) -> None:
        if not self._started:
            silent = self._unready_boats()
            if silent and time.monotonic() < self._start_deadline:
                return
            if silent:
                self.get_logger().warning(f"lockstep: no cmd_vel publisher or no listener for {silent} after "
                                          f"{self.params.lockstep_start_timeout} s; starting anyway")
            self._started = True
            self._publish_frame()
            self._await_answers()
            return
        if self._pending and time.monotonic() > self._deadline:
            missing = [self.params.boats[i] for i in sorted(self._pending)]
            self.lockstep_timeouts += 1
            for boat in missing:
                self.faults.drop(f"{boat}/cmd_vel", "no answer within lockstep_timeout")
            self.get_logger().warning(
                f"lockstep: no answer from {missing} within {self.params.lockstep_timeout} s at frame "
                f"{self.world.frame}; going on with their last commands", throttle_duration_sec=2.0)
            self._pending.clear()
            self._advance()

    def _advance(self) -> None:
        self._step_and_publish()
        self._await_answers()

    def _await_answers(self) -> None:
        self._pending = set(self._lockstep_index)
        wait = self.params.lockstep_start_timeout if self.world.frame == 0 else self.params.lockstep_timeout
        self._deadline = time.monotonic() + wait

    def _step_and_publish(self) -> None:
        result = self.world.step(self._cmd)  # commands are finite: the callback filters them
        self._last_reward = result.reward
        names = self.world.course.target_names
        for b in range(self.world.n_boats):
            events = result.events(b)
            if events and events[0] == "target_reached":
                reached = (self.world.target_index[b] - 1) % len(names)
                events[0] = f"target_reached:{names[reached]}"
            self._last_events[b] = events
        self._publish_frame()

    def _topic(self, i: int, leaf: str) -> str:
        name = f"{self.params.boats[i]}/{leaf}"
        ns = self.get_namespace().rstrip("/")
        return f"{ns}/{name}"

    # --- outputs -------------------------------------------------------------------------

    def _publish_frame(self) -> None:
        obs = self.world.observe()
        stamp = frame_stamp(obs.frame, self._rate)
        self._clock_msg.clock = stamp
        self._clock_pub.publish(self._clock_msg)
        tw = self._true_wind_msg
        tw.header.stamp = stamp
        tw.vector.x, tw.vector.y = float(obs.true_wind_map[0]), float(obs.true_wind_map[1])
        self._true_wind_pub.publish(tw)
        target = obs.target_ranges.astype(np.float32)
        boundary = obs.boundary_ranges.astype(np.float32)
        for b, io in enumerate(self._boats):
            for event in self._last_events[b]:
                io.event_pub.publish(String(data=event))
            io.reward.data = float(self._last_reward[b])
            io.reward_pub.publish(io.reward)
            x, y, yaw = obs.pose[b]
            odom = io.odom
            odom.header.stamp = stamp
            odom.pose.pose.position.x = float(x)
            odom.pose.pose.position.y = float(y)
            odom.pose.pose.orientation.z = math.sin(0.5 * yaw)
            odom.pose.pose.orientation.w = math.cos(0.5 * yaw)
            odom.twist.twist.linear.x = float(obs.velocity_body[b, 0])
            odom.twist.twist.linear.y = float(obs.velocity_body[b, 1])
            odom.twist.twist.angular.z = float(obs.applied_yaw_rate_radps[b])
            io.odom_pub.publish(odom)
            io.wind.header.stamp = stamp
            io.wind.vector.x = float(obs.apparent_wind_body[b, 0])
            io.wind.vector.y = float(obs.apparent_wind_body[b, 1])
            io.wind_pub.publish(io.wind)
            io.target.header.stamp = stamp
            io.target.ranges = array.array("f", target[b].tobytes())
            io.target_pub.publish(io.target)
            io.boundary.header.stamp = stamp
            io.boundary.ranges = array.array("f", boundary[b].tobytes())
            io.boundary_pub.publish(io.boundary)
        self._last_reward = np.zeros(self.world.n_boats)
        self._last_events = [[] for _ in self._boats]
        self.frames_published += 1

    def _publish_diagnostics(self) -> None:
        p = self.params
        counts = [("frames", self.world.frame), ("lockstep_timeouts", self.lockstep_timeouts),
                  ("realtime_late_frames", self.realtime_late_frames),
                  ("realtime_given_up_frames", self.realtime_dropped_frames)]
        counts += [(f"unanswered_frames:{b}", int(n)) for b, n in zip(p.boats, self.unanswered_frames, strict=True)]
        misses = sum(v for k, v in counts if k != "frames")
        status = DiagnosticStatus(name=f"{self.get_name()}: {p.mode} stepping",
                                  hardware_id=self.get_fully_qualified_name())
        growing = misses > self._reported_misses
        status.level = DiagnosticStatus.WARN if growing else DiagnosticStatus.OK
        status.message = "frames late or unanswered since the last report" if growing else "on schedule"
        status.values = [KeyValue(key=k, value=str(v)) for k, v in counts]
        self._reported_misses = misses
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics_pub.publish(msg)

    def _publish_markers(self) -> None:
        self._markers_pub.publish(course_markers(self.world, frame_stamp(self.world.frame, self._rate)))


def raise_invalid(name, value, reason):
    from rclpy.exceptions import InvalidParameterValueException

    raise InvalidParameterValueException(name, value, reason)


def _color(r, g, b, a=1.0) -> ColorRGBA:
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def _outline(marker_id, ns, polygon, color, stamp, width=0.5) -> Marker:
    m = Marker(ns=ns, id=marker_id, type=Marker.LINE_STRIP, action=Marker.ADD)
    m.header.frame_id = "map"
    m.header.stamp = stamp
    m.pose.orientation.w = 1.0
    m.scale.x = width
    m.color = color
    m.points = [Point(x=float(x), y=float(y)) for x, y in list(polygon) + [polygon[0]]]
    return m


def course_markers(world: World, stamp) -> MarkerArray:
    """Navigable area, targets (the first boat's current one bright), boats, wind, dead-zone sectors."""
    obs = world.observe()
    course = world.course
    markers = [_outline(0, "boundary", course.boundary, _color(0.1, 0.1, 0.1), stamp)]
    current = int(obs.target_index[0])
    for k, target in enumerate(course.targets):
        bright = k == current
        markers.append(_outline(k, "targets", target, _color(0.0, 0.8 if bright else 0.4, 0.0, 1.0 if bright else 0.4),
                                stamp, 1.0 if bright else 0.5))
    wind = obs.true_wind_map
    speed = float(np.linalg.norm(wind))
    centre = course.boundary.mean(axis=0)
    arrow = Marker(ns="wind", id=0, type=Marker.ARROW, action=Marker.ADD)
    arrow.header.frame_id = "map"
    arrow.header.stamp = stamp
    arrow.pose.orientation.w = 1.0
    arrow.scale.x, arrow.scale.y, arrow.scale.z = 1.0, 2.0, 2.0
    arrow.color = _color(0.2, 0.4, 1.0)
    tail = centre - 2.0 * wind
    arrow.points = [Point(x=float(tail[0]), y=float(tail[1])), Point(x=float(centre[0]), y=float(centre[1]))]
    markers.append(arrow)
    from_rad = math.atan2(-wind[1], -wind[0]) if speed > 0 else 0.0
    half = math.radians(world.config.dead_zone_half_angle_deg)
    for b, name in enumerate(world.boat_names):
        x, y, yaw = obs.pose[b]
        boat = Marker(ns="boats", id=b, type=Marker.ARROW, action=Marker.ADD, text=name)
        boat.header.frame_id = "map"
        boat.header.stamp = stamp
        boat.pose.position.x, boat.pose.position.y = float(x), float(y)
        boat.pose.orientation.z, boat.pose.orientation.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
        boat.scale.x, boat.scale.y, boat.scale.z = 4.0, 1.5, 1.5
        boat.color = _color(0.9, 0.3, 0.0) if b == 0 else _color(0.6, 0.0, 0.8)
        markers.append(boat)
        sector = Marker(ns="dead_zone", id=b, type=Marker.TRIANGLE_LIST, action=Marker.ADD)
        sector.header.frame_id = "map"
        sector.header.stamp = stamp
        sector.pose.orientation.w = 1.0
        sector.scale.x = sector.scale.y = sector.scale.z = 1.0
        sector.color = _color(0.5, 0.5, 0.5, 0.3)
        edges = np.linspace(from_rad - half, from_rad + half, 9)
        radius = 10.0
        for a0, a1 in zip(edges[:-1], edges[1:], strict=True):
            sector.points += [Point(x=float(x), y=float(y)),
                              Point(x=float(x + radius * math.cos(a0)), y=float(y + radius * math.sin(a0))),
                              Point(x=float(x + radius * math.cos(a1)), y=float(y + radius * math.sin(a1)))]
        markers.append(sector)
    return MarkerArray(markers=markers)


def main(args=None):
    sys.exit(run(SimNode, args))


if __name__ == "__main__":
    main()
