"""geometry_msgs/Vector3Stamped <-> corridor offsets, and velocities as TwistStamped."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped, Vector3Stamped

from uav_corridor.common.measurements import CorridorOffsetMeasurement
from uav_corridor.ros.conversions.errors import require_finite
from uav_corridor.ros.conversions.stamps import s_to_stamp, stamp_to_s


def vector3_to_offset(msg: Vector3Stamped) -> CorridorOffsetMeasurement:
    """/vision/corridor_offset (x unused, y = y_r, z = z_r) -> CorridorOffsetMeasurement."""
    v = msg.vector
    y_r, z_r = require_finite(np.array([v.y, v.z]), "corridor offset")
    return CorridorOffsetMeasurement(stamp_to_s(msg.header.stamp), float(y_r), float(z_r))


def offset_to_vector3(y_r: float, z_r: float, stamp: Time, frame_id: str) -> Vector3Stamped:
    """Offsets of one frame -> Vector3Stamped (x = 0 unused, y = y_r, z = z_r). The frame's
    stamp is passed as the message Time so that it is carried exactly (a float of seconds
    since the epoch would lose the nanoseconds that pair the frame's messages)."""
    msg = Vector3Stamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.vector.y, msg.vector.z = (float(v) for v in require_finite(np.array([y_r, z_r]),
                                                                   "offsets"))
    return msg


def velocity_to_twist(velocity_m_s: np.ndarray, stamp_s: float, frame_id: str) -> TwistStamped:
    """A linear velocity (3,) in `frame_id` as TwistStamped (angular left zero)."""
    msg = TwistStamped()
    msg.header.stamp = s_to_stamp(stamp_s)
    msg.header.frame_id = frame_id
    lin = msg.twist.linear
    lin.x, lin.y, lin.z = (float(v) for v in velocity_m_s)
    return msg
