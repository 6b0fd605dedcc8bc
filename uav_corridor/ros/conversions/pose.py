"""geometry_msgs/PoseStamped <-> mocap poses, hover goals, controller setpoints, camera pose."""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from scipy.spatial.transform import Rotation

from uav_corridor.common.measurements import PoseMeasurement
from uav_corridor.control.reference import Setpoint
from uav_corridor.ros.conversions.errors import MessageConversionError, require_finite
from uav_corridor.ros.conversions.stamps import s_to_stamp, stamp_to_s

Point3 = tuple[float, float, float]


def pose_to_measurement(msg: PoseStamped) -> PoseMeasurement:
    p, q = msg.pose.position, msg.pose.orientation
    quat = require_finite(np.array([q.x, q.y, q.z, q.w]), "orientation")
    norm = float(np.linalg.norm(quat))
    if not math.isclose(norm, 1.0, abs_tol=1e-3):
        raise MessageConversionError(f"orientation quaternion has norm {norm:.4f}")
    return PoseMeasurement(stamp_to_s(msg.header.stamp),
                           require_finite(np.array([p.x, p.y, p.z]), "position"), quat / norm)


def measurement_to_pose(m: PoseMeasurement, frame_id: str) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = s_to_stamp(m.stamp_s)
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = map(float, m.position_m)
    q = msg.pose.orientation
    q.x, q.y, q.z, q.w = map(float, m.orientation_xyzw)
    return msg


def pose_to_goal(msg: PoseStamped) -> tuple[Point3, float | None]:
    """Hover goal -> (world point, yaw or None when the orientation is unset/invalid)."""
    p, q = msg.pose.position, msg.pose.orientation
    point = require_finite(np.array([p.x, p.y, p.z]), "goal position")
    quat = np.array([q.x, q.y, q.z, q.w])
    yaw = None
    if np.all(np.isfinite(quat)) and abs(float(np.linalg.norm(quat)) - 1.0) < 1e-3:
        x, y, z, w = (float(v) for v in quat)
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (float(point[0]), float(point[1]), float(point[2])), yaw


def setpoint_to_pose(setpoint: Setpoint, stamp_s: float, frame_id: str) -> PoseStamped:
    """The controller's reference (`control.reference.Setpoint`) as a PoseStamped: its
    position and its heading (yaw about world z)."""
    msg = PoseStamped()
    msg.header.stamp = s_to_stamp(stamp_s)
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = map(
        float, setpoint.position_m)
    half = 0.5 * float(setpoint.yaw_rad)
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(half), math.cos(half)
    return msg


def corridor_pose_to_pose(position: Point3, rotation: np.ndarray, stamp: Time,
                          frame_id: str) -> PoseStamped:
    """Camera pose in the corridor frame: position and orientation R_k_from_c = R_c_from_k^T
    (the camera optical frame's axes in the corridor frame)."""
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    p = msg.pose.position
    p.x, p.y, p.z = (float(v) for v in require_finite(np.asarray(position, float), "position"))
    x, y, z, w = Rotation.from_matrix(np.asarray(rotation, float).T).as_quat()
    q = msg.pose.orientation
    q.x, q.y, q.z, q.w = float(x), float(y), float(z), float(w)
    return msg
