"""One frame of the world on the graph: per boat odom, apparent wind, both scans, reward and events;
``/clock`` and the true wind. Each per-frame message is serialised once into a template
(``sail_common.wire_out``) whose changing values are patched in every frame and published as bytes:
rclpy's conversion of a Python message costs more than the frame's physics."""

from __future__ import annotations

import math

from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sail_common.records import REWARD
from sail_common.wire_out import ClockTemplate, OdometryTemplate, RecordTemplate, ScanTemplate, VectorTemplate
from sensor_msgs.msg import LaserScan, PointCloud2
from std_msgs.msg import Header, String

from sail_sim.core import Observation, StepResult, World
from sail_sim.core.referee import wire_events

RANGE_MAX_M = 1.0e6  # LaserScan.range_max: finite and beyond any course


def stream_publisher(node: Node, kind, topic: str, qos):
    """A per-frame publisher without rclpy's default QoS-event handlers: each would add a waitable
    to every executor wait, which costs the lockstep loop more than the warnings are worth
    (a subscriber with an incompatible QoS still gets its own warning)."""
    return node.create_publisher(kind, topic, qos,
                                 event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))


def _scan(frame_id: str, n_rays: int) -> ScanTemplate:
    msg = LaserScan()
    msg.header.frame_id = frame_id
    msg.angle_min = 0.0
    msg.angle_increment = math.radians(360.0 / n_rays)
    msg.angle_max = msg.angle_increment * (n_rays - 1)
    msg.range_min = 0.0
    msg.range_max = RANGE_MAX_M
    msg.ranges = [0.0] * n_rays
    return ScanTemplate(msg)


class ScanOutputs:
    """A boat's two range scans, ``<prefix>scan/target`` and ``<prefix>scan/boundary`` (LaserScan over the
    world's rays), in the frame ``frame_id`` (the boat's body frame); sim_node's and chart_ranger_node's."""

    def __init__(self, node: Node, prefix: str, frame_id: str, n_rays: int, qos):
        self.target_pub = stream_publisher(node, LaserScan, f"{prefix}scan/target", qos)
        self.boundary_pub = stream_publisher(node, LaserScan, f"{prefix}scan/boundary", qos)
        self.n_rays = n_rays
        self.set_frame_id(frame_id)

    def set_frame_id(self, frame_id: str) -> None:
        """The frame of the scans from now on (chart_ranger_node's follows its odom's)."""
        self.frame_id = frame_id
        self.target = _scan(frame_id, self.n_rays)
        self.boundary = _scan(frame_id, self.n_rays)

    def publish(self, stamp, target: np.ndarray, boundary: np.ndarray) -> None:
        """Both scans of float32 ranges (n_rays,), stamped ``stamp``."""
        self.target_pub.publish(self.target.bytes_of(stamp, target))
        self.boundary_pub.publish(self.boundary.bytes_of(stamp, boundary))


class RefereeOutputs:
    """A boat's ``<prefix>reward`` (a ``REWARD`` record, one per frame) and ``<prefix>event`` (one String per
    event); sim_node's and referee_node's."""

    def __init__(self, node: Node, prefix: str, qos):
        self.reward_pub = stream_publisher(node, PointCloud2, f"{prefix}reward", qos)
        self.event_pub = stream_publisher(node, String, f"{prefix}event", qos)
        self.reward = RecordTemplate(REWARD.message(np.zeros(REWARD.size), Header().stamp))

    def publish(self, reward: float, events: list[str], stamp) -> None:
        """The reward of the frame that ended at ``stamp``, after its events."""
        for event in events:
            self.event_pub.publish(String(data=event))
        self.reward_pub.publish(self.reward.bytes_of(stamp, np.array((reward,))))


class BoatOutputs:
    """One boat's per-frame publishers and their reusable messages; the scans and the referee's outputs only
    when the sim publishes them (else other nodes do: ``left_to_others``)."""

    def __init__(self, node: Node, boat: str, qos, n_rays: int, scans: bool = True, referee: bool = True):
        self.odom_pub = stream_publisher(node, Odometry, f"{boat}/odom", qos)
        self.wind_pub = stream_publisher(node, Vector3Stamped, f"{boat}/apparent_wind", qos)
        base = f"{boat}/base_link"
        self.scans = ScanOutputs(node, f"{boat}/", base, n_rays, qos) if scans else None
        self.referee = RefereeOutputs(node, f"{boat}/", qos) if referee else None
        odom = Odometry()
        odom.header.frame_id = "map"
        odom.child_frame_id = base
        self.odom = OdometryTemplate(odom)
        wind = Vector3Stamped()
        wind.header.frame_id = base
        self.wind = VectorTemplate(wind)
        others = ([] if scans else ["scan/target", "scan/boundary"]) + ([] if referee else ["reward"])
        self.left_to_others = [node.resolve_topic_name(f"{boat}/{leaf}") for leaf in others]

    @property
    def per_frame(self) -> tuple:
        """The sim's publishers of every frame (``event`` is only for events)."""
        scans = (self.scans.target_pub, self.scans.boundary_pub) if self.scans else ()
        return (self.odom_pub, self.wind_pub, *scans, *((self.referee.reward_pub,) if self.referee else ()))

    def publish(self, obs: Observation, b: int, stamp, ranges: tuple[np.ndarray, np.ndarray] | None) -> None:
        """Boat ``b``'s odom, apparent wind and (with ``ranges``) scans of ``obs``, stamped ``stamp``."""
        half_yaw = 0.5 * float(obs.pose[b, 2])  # a pure rotation about z (sail_common.messages.set_yaw)
        self.odom_pub.publish(self.odom.bytes_of(
            stamp, (float(obs.pose[b, 0]), float(obs.pose[b, 1]), 0.0),
            (0.0, 0.0, math.sin(half_yaw), math.cos(half_yaw)),
            (float(obs.velocity_body[b, 0]), float(obs.velocity_body[b, 1]), 0.0),
            (0.0, 0.0, float(obs.applied_yaw_rate_radps[b]))))
        self.wind_pub.publish(self.wind.bytes_of(stamp, float(obs.apparent_wind_body[b, 0]),
                                                 float(obs.apparent_wind_body[b, 1])))
        if self.scans is not None:
            self.scans.publish(stamp, ranges[0][b], ranges[1][b])


class FrameOutputs:
    """Every per-frame output of the world, published for one frame at a time; without ``scans`` or
    ``referee`` the boats' scans or rewards and events are left to other nodes."""

    def __init__(self, node: Node, world: World, qos, scans: bool = True, referee: bool = True):
        self.world = world
        self.scans = scans
        self.boats = [BoatOutputs(node, b, qos, world.config.n_rays, scans, referee) for b in world.boat_names]
        self.clock_pub = stream_publisher(node, ClockMsg, "/clock", qos)
        self._true_wind_pub = stream_publisher(node, Vector3Stamped, "wind", qos)
        self._clock = ClockTemplate(ClockMsg())
        true_wind = Vector3Stamped()
        true_wind.header.frame_id = "map"
        self._true_wind = VectorTemplate(true_wind)

    @property
    def world_per_frame(self) -> tuple:
        """The publishers of every frame that are not a boat's: ``/clock`` and the true wind."""
        return (self.clock_pub, self._true_wind_pub)

    def publish(self, stamp, result: StepResult | None) -> None:
        """The world's current frame, stamped ``stamp``, with the rewards and events of ``result`` (the
        step that led to it; None for frame 0: reward 0, no events)."""
        obs = self.world.observe()
        self.clock_pub.publish(self._clock.bytes_of(stamp))
        self._true_wind_pub.publish(self._true_wind.bytes_of(stamp, float(obs.true_wind_map[0]),
                                                             float(obs.true_wind_map[1])))
        ranges = (obs.target_ranges.astype(np.float32), obs.boundary_ranges.astype(np.float32)) if self.scans else None
        for b, boat in enumerate(self.boats):
            if boat.referee is not None:
                if result is None:
                    boat.referee.publish(0.0, [], stamp)
                else:
                    boat.referee.publish(float(result.reward[b]), wire_events(
                        result.events(b), self.world.course.target_names, int(obs.target_index[b])), stamp)
            boat.publish(obs, b, stamp, ranges)
