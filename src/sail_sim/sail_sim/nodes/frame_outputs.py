"""One frame of the world on the graph: per boat odom, apparent wind, both scans, reward and events;
``/clock`` and the true wind. Messages are built once and refilled every frame."""

from __future__ import annotations

import array
import math

from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sail_common.messages import set_yaw
from sail_common.records import REWARD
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


def _scan(frame_id: str, n_rays: int) -> LaserScan:
    msg = LaserScan()
    msg.header.frame_id = frame_id
    msg.angle_min = 0.0
    msg.angle_increment = math.radians(360.0 / n_rays)
    msg.angle_max = msg.angle_increment * (n_rays - 1)
    msg.range_min = 0.0
    msg.range_max = RANGE_MAX_M
    return msg


class ScanOutputs:
    """A boat's two range scans, ``<prefix>scan/target`` and ``<prefix>scan/boundary`` (LaserScan over the
    world's rays), in the frame ``frame_id`` (the boat's body frame); sim_node's and chart_ranger_node's."""

    def __init__(self, node: Node, prefix: str, frame_id: str, n_rays: int, qos):
        self.target_pub = stream_publisher(node, LaserScan, f"{prefix}scan/target", qos)
        self.boundary_pub = stream_publisher(node, LaserScan, f"{prefix}scan/boundary", qos)
        self.target = _scan(frame_id, n_rays)
        self.boundary = _scan(frame_id, n_rays)

    def publish(self, stamp, target: np.ndarray, boundary: np.ndarray) -> None:
        """Both scans of float32 ranges (n_rays,), stamped ``stamp``."""
        for msg, pub, values in ((self.target, self.target_pub, target), (self.boundary, self.boundary_pub,
                                                                          boundary)):
            msg.header.stamp = stamp
            msg.ranges = array.array("f", values.tobytes())
            pub.publish(msg)


class RefereeOutputs:
    """A boat's ``<prefix>reward`` (a ``REWARD`` record, one per frame) and ``<prefix>event`` (one String per
    event); sim_node's and referee_node's."""

    def __init__(self, node: Node, prefix: str, qos):
        self.reward_pub = stream_publisher(node, PointCloud2, f"{prefix}reward", qos)
        self.event_pub = stream_publisher(node, String, f"{prefix}event", qos)
        self.reward = REWARD.message(np.zeros(REWARD.size), Header().stamp)

    def publish(self, reward: float, events: list[str], stamp) -> None:
        """The reward of the frame that ended at ``stamp``, after its events."""
        for event in events:
            self.event_pub.publish(String(data=event))
        self.reward.header.stamp = stamp
        self.reward.data = np.float32(reward).tobytes()
        self.reward_pub.publish(self.reward)


class BoatOutputs:
    """One boat's per-frame publishers and their reusable messages; the scans and the referee's outputs only
    when the sim publishes them (else other nodes do: ``left_to_others``)."""

    def __init__(self, node: Node, boat: str, qos, n_rays: int, scans: bool = True, referee: bool = True):
        self.odom_pub = stream_publisher(node, Odometry, f"{boat}/odom", qos)
        self.wind_pub = stream_publisher(node, Vector3Stamped, f"{boat}/apparent_wind", qos)
        base = f"{boat}/base_link"
        self.scans = ScanOutputs(node, f"{boat}/", base, n_rays, qos) if scans else None
        self.referee = RefereeOutputs(node, f"{boat}/", qos) if referee else None
        self.odom = Odometry()
        self.odom.header.frame_id = "map"
        self.odom.child_frame_id = base
        self.wind = Vector3Stamped()
        self.wind.header.frame_id = base
        others = ([] if scans else ["scan/target", "scan/boundary"]) + ([] if referee else ["reward"])
        self.left_to_others = [node.resolve_topic_name(f"{boat}/{leaf}") for leaf in others]

    @property
    def per_frame(self) -> tuple:
        """The sim's publishers of every frame (``event`` is only for events)."""
        scans = (self.scans.target_pub, self.scans.boundary_pub) if self.scans else ()
        return (self.odom_pub, self.wind_pub, *scans, *((self.referee.reward_pub,) if self.referee else ()))

    def publish(self, obs: Observation, b: int, stamp, ranges: tuple[np.ndarray, np.ndarray] | None) -> None:
        """Boat ``b``'s odom, apparent wind and (with ``ranges``) scans of ``obs``, stamped ``stamp``."""
        odom = self.odom
        odom.header.stamp = stamp
        odom.pose.pose.position.x = float(obs.pose[b, 0])
        odom.pose.pose.position.y = float(obs.pose[b, 1])
        set_yaw(odom.pose.pose.orientation, float(obs.pose[b, 2]))
        odom.twist.twist.linear.x = float(obs.velocity_body[b, 0])
        odom.twist.twist.linear.y = float(obs.velocity_body[b, 1])
        odom.twist.twist.angular.z = float(obs.applied_yaw_rate_radps[b])
        self.odom_pub.publish(odom)
        self.wind.header.stamp = stamp
        self.wind.vector.x = float(obs.apparent_wind_body[b, 0])
        self.wind.vector.y = float(obs.apparent_wind_body[b, 1])
        self.wind_pub.publish(self.wind)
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
        self._clock = ClockMsg()
        self._true_wind = Vector3Stamped()
        self._true_wind.header.frame_id = "map"

    def publish(self, stamp, result: StepResult | None) -> None:
        """The world's current frame, stamped ``stamp``, with the rewards and events of ``result`` (the
        step that led to it; None for frame 0: reward 0, no events)."""
        obs = self.world.observe()
        self._clock.clock = stamp
        self.clock_pub.publish(self._clock)
        self._true_wind.header.stamp = stamp
        self._true_wind.vector.x, self._true_wind.vector.y = float(obs.true_wind_map[0]), float(obs.true_wind_map[1])
        self._true_wind_pub.publish(self._true_wind)
        ranges = (obs.target_ranges.astype(np.float32), obs.boundary_ranges.astype(np.float32)) if self.scans else None
        for b, boat in enumerate(self.boats):
            if boat.referee is not None:
                if result is None:
                    boat.referee.publish(0.0, [], stamp)
                else:
                    boat.referee.publish(float(result.reward[b]), wire_events(
                        result.events(b), self.world.course.target_names, int(obs.target_index[b])), stamp)
            boat.publish(obs, b, stamp, ranges)
