"""Small conversions between messages and numbers that several nodes and tests share."""

from __future__ import annotations

import math


def yaw_of_quaternion(q) -> float:
    """The yaw (rad, CCW about z) of a quaternion with fields x, y, z, w (any norm > 0)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), q.w * q.w + q.x * q.x - q.y * q.y - q.z * q.z)


def set_yaw(q, yaw_rad: float) -> None:
    """Set quaternion ``q`` (fields x, y, z, w) to a pure rotation of ``yaw_rad`` about z."""
    q.x = q.y = 0.0
    q.z = math.sin(0.5 * yaw_rad)
    q.w = math.cos(0.5 * yaw_rad)


QUATERNION_NORM_TOLERANCE = 1e-3  # a unit quaternion's norm, as float64 odometry carries it


def pose_fault(pose) -> str | None:
    """Why a geometry_msgs/Pose breaks the contract (a finite position, a finite unit quaternion), or None.
    A non-unit quaternion is refused rather than normalised: it says its sender is broken."""
    p, q = pose.position, pose.orientation
    if not all(math.isfinite(v) for v in (p.x, p.y, p.z)):
        return "non-finite position"
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)  # NaN if any component is
    if not abs(norm - 1.0) <= QUATERNION_NORM_TOLERANCE:
        return "orientation not a unit quaternion"
    return None


MAP_FRAME = "map"  # REP-105: the fixed frame of every pose and of the course


def odometry_fault(odom) -> str | None:
    """Why a nav_msgs/Odometry is not a boat's pose in ``map`` with a finite body velocity (``pose_fault``,
    then ``header.frame_id``, then ``twist.linear`` x and y), or None."""
    fault = pose_fault(odom.pose.pose)
    if fault is not None:
        return fault
    if odom.header.frame_id != MAP_FRAME:
        return f"header.frame_id is not {MAP_FRAME}"
    v = odom.twist.twist.linear
    if not (math.isfinite(v.x) and math.isfinite(v.y)):
        return "non-finite velocity"
    return None


def odom_pose_velocity(odom) -> tuple[str | None, tuple | None]:
    """A boat's pose (x m, y m, yaw rad) and body velocity (surge, sway m/s) of a nav_msgs/Odometry as
    ``(None, (pose, velocity))`` arrays, or ``(fault, None)``: ``pose_fault``, or a non-finite velocity."""
    import numpy as np

    fault = pose_fault(odom.pose.pose)
    if fault is not None:
        return fault, None
    p, t = odom.pose.pose.position, odom.twist.twist.linear
    velocity = np.array([t.x, t.y])
    if not np.isfinite(velocity).all():
        return "non-finite velocity", None
    return None, (np.array([p.x, p.y, yaw_of_quaternion(odom.pose.pose.orientation)]), velocity)
