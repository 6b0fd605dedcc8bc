"""/vision/odometry (nav_msgs/Odometry in the corridor frame) <-> CorridorOdometryMeasurement.

Layout (visual_odometry_node): header.frame_id `corridor`, child_frame_id `base_link`;
pose.position = (travelled along the corridor since the odometry started, y, z) of
base_link; pose.orientation = base_link in the corridor frame; pose.covariance diagonal =
(travelled variance, y and z variances, the attitude variance on the three axes), the rest
zero; the twist is not measured (zero, variance 1e6 on its diagonal).
"""

from __future__ import annotations

import math

import numpy as np
from nav_msgs.msg import Odometry

from uav_corridor.common.measurements import CorridorOdometryMeasurement
from uav_corridor.ros.conversions.errors import MessageConversionError, require_finite
from uav_corridor.ros.conversions.stamps import stamp_to_s

UNMEASURED_VARIANCE = 1e6


def vision_odometry_to_msg(m: CorridorOdometryMeasurement, stamp: object, frame_id: str,
                           child_frame_id: str) -> Odometry:
    """The measurement as Odometry; `stamp` is the frame's builtin_interfaces/Time (kept
    exactly, so that it matches the image's stamp)."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = (float(v) for v in require_finite(
        np.array([m.travelled_m, m.y_m, m.z_m]), "vision odometry position"))
    o.x, o.y, o.z, o.w = (float(v) for v in require_finite(
        np.asarray(m.orientation_xyzw, float), "vision odometry orientation"))
    att = m.attitude_std_rad ** 2
    cov = np.diag([m.travelled_var_m2, m.position_std_m[0] ** 2, m.position_std_m[1] ** 2,
                   att, att, att])
    msg.pose.covariance = require_finite(cov, "vision odometry covariance").ravel()
    msg.twist.covariance = (np.eye(6) * UNMEASURED_VARIANCE).ravel()
    return msg


def msg_to_vision_odometry(msg: Odometry) -> CorridorOdometryMeasurement:
    """Odometry (the layout above) -> measurement; raises on non-finite values, a bad
    quaternion or a non-positive variance."""
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    values = require_finite(np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w]), "vision odometry")
    cov = require_finite(np.asarray(msg.pose.covariance, float), "vision odometry covariance")
    diag = cov.reshape(6, 6).diagonal()
    if np.any(diag < 0) or np.any(diag[1:] <= 0):
        raise MessageConversionError(f"vision odometry variances {diag} must be positive")
    quat = values[3:]
    norm = float(np.linalg.norm(quat))
    if not math.isclose(norm, 1.0, abs_tol=1e-3):
        raise MessageConversionError(f"vision odometry quaternion has norm {norm:.4f}")
    att = float(np.sqrt(np.max(diag[3:])))
    return CorridorOdometryMeasurement(
        stamp_to_s(msg.header.stamp), float(values[0]), float(diag[0]), float(values[1]),
        float(values[2]), (float(np.sqrt(diag[1])), float(np.sqrt(diag[2]))), quat / norm, att)
