"""The course on ``course/markers`` (visualization_msgs/MarkerArray): navigable area, targets (the first
boat's current one bright), wind, boats and their dead-zone sectors; ``CourseMarkers`` publishes them."""

from __future__ import annotations

import math

from geometry_msgs.msg import Point
import numpy as np
from rclpy.node import Node
from sail_common.clock import frame_stamp
from sail_common.messages import set_yaw
from sail_common.qos import LATCHED
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from sail_sim.core import World


def _color(r, g, b, a=1.0) -> ColorRGBA:
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def _marker(ns: str, marker_id: int, kind: int, stamp, color: ColorRGBA) -> Marker:
    m = Marker(ns=ns, id=marker_id, type=kind, action=Marker.ADD)
    m.header.frame_id = "map"
    m.header.stamp = stamp
    m.pose.orientation.w = 1.0
    m.color = color
    return m


def _outline(marker_id, ns, polygon, color, stamp, width=0.5) -> Marker:
    m = _marker(ns, marker_id, Marker.LINE_STRIP, stamp, color)
    m.scale.x = width
    m.points = [Point(x=float(x), y=float(y)) for x, y in list(polygon) + [polygon[0]]]
    return m


def _wind_arrow(centre: np.ndarray, wind: np.ndarray, stamp) -> Marker:
    arrow = _marker("wind", 0, Marker.ARROW, stamp, _color(0.2, 0.4, 1.0))
    arrow.scale.x, arrow.scale.y, arrow.scale.z = 1.0, 2.0, 2.0
    tail = centre - 2.0 * wind
    arrow.points = [Point(x=float(tail[0]), y=float(tail[1])), Point(x=float(centre[0]), y=float(centre[1]))]
    return arrow


def _boat(b: int, name: str, pose: np.ndarray, stamp) -> Marker:
    boat = _marker("boats", b, Marker.ARROW, stamp, _color(0.9, 0.3, 0.0) if b == 0 else _color(0.6, 0.0, 0.8))
    boat.text = name
    boat.pose.position.x, boat.pose.position.y = float(pose[0]), float(pose[1])
    set_yaw(boat.pose.orientation, float(pose[2]))
    boat.scale.x, boat.scale.y, boat.scale.z = 4.0, 1.5, 1.5
    return boat


def _dead_zone(b: int, pose: np.ndarray, from_rad: float, half_rad: float, stamp, radius_m: float = 10.0) -> Marker:
    sector = _marker("dead_zone", b, Marker.TRIANGLE_LIST, stamp, _color(0.5, 0.5, 0.5, 0.3))
    sector.scale.x = sector.scale.y = sector.scale.z = 1.0
    x, y = float(pose[0]), float(pose[1])
    edges = np.linspace(from_rad - half_rad, from_rad + half_rad, 9)
    for a0, a1 in zip(edges[:-1], edges[1:], strict=True):
        sector.points += [Point(x=x, y=y),
                          Point(x=float(x + radius_m * math.cos(a0)), y=float(y + radius_m * math.sin(a0))),
                          Point(x=float(x + radius_m * math.cos(a1)), y=float(y + radius_m * math.sin(a1)))]
    return sector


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
    markers.append(_wind_arrow(course.boundary.mean(axis=0), wind, stamp))
    from_rad = math.atan2(-wind[1], -wind[0]) if float(np.linalg.norm(wind)) > 0 else 0.0
    half = math.radians(world.config.dead_zone_half_angle_deg)
    for b, name in enumerate(world.boat_names):
        markers += [_boat(b, name, obs.pose[b], stamp), _dead_zone(b, obs.pose[b], from_rad, half, stamp)]
    return MarkerArray(markers=markers)


class CourseMarkers:
    """``course/markers``, latched: published at once, then by ``refresh`` while it has a subscriber."""

    def __init__(self, node: Node, world: World):
        self._world = world
        self._publisher = node.create_publisher(MarkerArray, "course/markers", LATCHED)
        self.refresh(always=True)

    def refresh(self, always: bool = False) -> None:
        if not always and self._publisher.get_subscription_count() == 0:  # none listens: the latched ones stay
            return
        stamp = frame_stamp(self._world.frame, self._world.config.frame_rate_hz)
        self._publisher.publish(course_markers(self._world, stamp))
