"""nav_msgs/Odometry <-> StateEstimate, and the simulator's ground truth as Odometry.

nav_msgs' rule: the pose is in `header.frame_id` (world), the twist in `child_frame_id`
(base_link, FLU); the core's velocities are world-frame, so they are rotated on the way.
"""

from __future__ import annotations

import math

import numpy as np
from nav_msgs.msg import Odometry

from uav_corridor.common.measurements import StateEstimate
from uav_corridor.ros.conversions.errors import MessageConversionError
from uav_corridor.ros.conversions.stamps import s_to_stamp, stamp_to_s
from uav_corridor.sim.types import GroundTruth


def _world_from_body(x: float, y: float, z: float, w: float) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w). Written out because it runs for
    every odometry message (scipy's Rotation costs about 40 us a call)."""
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _odometry(stamp_s: float, frame_id: str, child_frame_id: str, position_m: np.ndarray,
              orientation_xyzw: np.ndarray, velocity_m_s: np.ndarray
              ) -> tuple[Odometry, np.ndarray]:
    """Odometry with the pose in `frame_id` and the world-frame velocity rotated into
    `child_frame_id`; also returns the body <- world rotation matrix."""
    msg = Odometry()
    msg.header.stamp = s_to_stamp(stamp_s)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = map(float, position_m)
    qx, qy, qz, qw = map(float, orientation_xyzw)
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = \
        qx, qy, qz, qw
    body_from_world = _world_from_body(qx, qy, qz, qw).T
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = map(
        float, body_from_world @ np.asarray(velocity_m_s, float))
    return msg, body_from_world


def estimate_to_odometry(est: StateEstimate, frame_id: str, child_frame_id: str) -> Odometry:
    """Odometry with the pose in `frame_id` and the twist in `child_frame_id` (nav_msgs rule)."""
    msg, r = _odometry(est.stamp_s, frame_id, child_frame_id, est.position_m,
                       est.orientation_xyzw, est.velocity_m_s)
    pose_cov = np.zeros((6, 6))
    pose_cov[:3, :3] = est.position_cov
    pose_cov[3:, 3:] = np.eye(3) * 1e-4 if est.orientation_cov is None else \
        est.orientation_cov  # passed through from the mocap, or the heading filter's
    twist_cov = np.zeros((6, 6))
    twist_cov[:3, :3] = r @ est.velocity_cov @ r.T
    twist_cov[3:, 3:] = np.eye(3) * 1e6  # angular rate is not estimated
    msg.pose.covariance = pose_cov.ravel()
    msg.twist.covariance = twist_cov.ravel()
    return msg


def odometry_to_estimate(msg: Odometry) -> StateEstimate:
    """Odometry -> StateEstimate with the velocity rotated back into the world frame; raises
    on non-finite values or a quaternion far from unit norm."""
    pose, twist = msg.pose.pose, msg.twist.twist
    o, p, v = pose.orientation, pose.position, twist.linear
    values = (o.x, o.y, o.z, o.w, p.x, p.y, p.z, v.x, v.y, v.z)
    if not all(math.isfinite(x) for x in values):
        raise MessageConversionError("non-finite odometry")
    norm = math.sqrt(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w)
    if norm < 0.5:
        raise MessageConversionError(f"orientation quaternion has norm {norm:.4f}")
    quat = (o.x / norm, o.y / norm, o.z / norm, o.w / norm)
    r = _world_from_body(*quat)
    twist_cov = np.asarray(msg.twist.covariance, float).reshape(6, 6)[:3, :3]
    return StateEstimate(
        stamp_s=stamp_to_s(msg.header.stamp),
        position_m=np.array([p.x, p.y, p.z]),
        velocity_m_s=r @ np.array([v.x, v.y, v.z]),
        orientation_xyzw=np.array(quat),
        position_cov=np.asarray(msg.pose.covariance, float).reshape(6, 6)[:3, :3],
        velocity_cov=r @ twist_cov @ r.T,
    )


def ground_truth_to_odometry(truth: GroundTruth, frame_id: str = "world",
                             child_frame_id: str = "base_link") -> Odometry:
    """`sim.types.GroundTruth` -> Odometry: pose in `frame_id`, twist (linear and angular) in
    `child_frame_id` as nav_msgs requires; covariances zero (it is the truth)."""
    msg, _ = _odometry(truth.stamp_s, frame_id, child_frame_id, truth.position_m,
                       truth.orientation_xyzw, truth.velocity_m_s)
    twist = msg.twist.twist
    twist.angular.x, twist.angular.y, twist.angular.z = map(float, truth.angular_velocity_rad_s)
    return msg
