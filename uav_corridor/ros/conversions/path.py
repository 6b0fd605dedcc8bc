"""nav_msgs/Path <-> world waypoints (orientations are not used)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path

from uav_corridor.ros.conversions.errors import MessageConversionError, require_finite
from uav_corridor.ros.conversions.stamps import s_to_stamp

Point3 = tuple[float, float, float]


def path_to_waypoints(msg: Path) -> list[Point3]:
    points = []
    for i, pose in enumerate(msg.poses):
        p = pose.pose.position
        v = require_finite(np.array([p.x, p.y, p.z]), f"path pose {i}")
        points.append((float(v[0]), float(v[1]), float(v[2])))
    if not points:
        raise MessageConversionError("path has no poses")
    return points


def waypoints_to_path(waypoints: Sequence[Point3], stamp_s: float,
                      frame_id: str = "world") -> Path:
    """World waypoints -> nav_msgs/Path (identity orientations)."""
    msg = Path()
    msg.header.stamp = s_to_stamp(stamp_s)
    msg.header.frame_id = frame_id
    for point in waypoints:
        pose = PoseStamped()
        pose.header = msg.header
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = map(float, point)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg
