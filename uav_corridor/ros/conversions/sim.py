"""The simulator's events as messages (its ground truth is in `odometry`)."""

from __future__ import annotations

from geometry_msgs.msg import PointStamped

from uav_corridor.ros.conversions.stamps import s_to_stamp
from uav_corridor.sim.types import ContactEvent


def contact_to_point(event: ContactEvent, frame_id: str = "world") -> PointStamped:
    """`sim.types.ContactEvent` -> PointStamped at the contact point."""
    msg = PointStamped()
    msg.header.stamp = s_to_stamp(event.stamp_s)
    msg.header.frame_id = frame_id
    msg.point.x, msg.point.y, msg.point.z = map(float, event.position_m)
    return msg
