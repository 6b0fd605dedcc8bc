"""The one place where ROS messages become core types and back.

Everything else in the ROS layer calls these; the core never sees a message. Conversions of
outside data raise `MessageConversionError` (a ValueError) with a clear reason, which the
nodes count and log instead of crashing.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image, Joy

from uav_corridor.control.command import AttitudeThrustCommand
from uav_corridor.estimation.types import PoseMeasurement, StateEstimate
from uav_corridor.vision.camera import CameraInfoError, CameraModel


class MessageConversionError(ValueError):
    """A message that cannot be turned into a core type (bad encoding, size, values)."""


# --- time ------------------------------------------------------------------------------------

def stamp_to_s(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def s_to_stamp(t_s: float) -> Time:
    ns = round(t_s * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


# --- images (cv_bridge is not installable here; this covers the encodings we use) ------------

#: encoding -> (numpy dtype, channels)
IMAGE_ENCODINGS: dict[str, tuple[np.dtype, int]] = {
    "bgr8": (np.dtype(np.uint8), 3),
    "rgb8": (np.dtype(np.uint8), 3),
    "mono8": (np.dtype(np.uint8), 1),
    "bgra8": (np.dtype(np.uint8), 4),
    "rgba8": (np.dtype(np.uint8), 4),
    "mono16": (np.dtype(np.uint16), 1),
    "16UC1": (np.dtype(np.uint16), 1),
}


def image_to_array(msg: Image) -> np.ndarray:
    """sensor_msgs/Image -> HxW or HxWxC array (a view when the layout allows)."""
    if msg.encoding not in IMAGE_ENCODINGS:
        raise MessageConversionError(f"unsupported image encoding '{msg.encoding}'")
    dtype, channels = IMAGE_ENCODINGS[msg.encoding]
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if height == 0 or width == 0:
        raise MessageConversionError(f"zero-size image {width}x{height}")
    row_bytes = width * channels * dtype.itemsize
    if step < row_bytes:
        raise MessageConversionError(f"image step {step} < width*channels*size {row_bytes}")
    data = msg.data
    if len(data) != step * height:
        raise MessageConversionError(
            f"image data is {len(data)} bytes, expected step*height = {step * height}")
    buf = np.frombuffer(data, dtype=np.uint8).reshape(height, step)[:, :row_bytes]
    if dtype.itemsize > 1:
        order = ">" if msg.is_bigendian else "<"
        arr = buf.copy().view(dtype.newbyteorder(order)).astype(dtype)
    else:
        arr = buf
    arr = arr.reshape(height, width, channels)
    return arr[:, :, 0] if channels == 1 else arr


def array_to_image(array: np.ndarray, encoding: str, stamp: Time, frame_id: str) -> Image:
    """HxW or HxWxC array -> sensor_msgs/Image with the given encoding."""
    if encoding not in IMAGE_ENCODINGS:
        raise MessageConversionError(f"unsupported image encoding '{encoding}'")
    dtype, channels = IMAGE_ENCODINGS[encoding]
    arr = np.ascontiguousarray(array)
    got_channels = 1 if arr.ndim == 2 else arr.shape[2]
    if arr.dtype != dtype or got_channels != channels or arr.ndim not in (2, 3):
        raise MessageConversionError(
            f"array {arr.shape} {arr.dtype} does not match encoding {encoding}")
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(arr.shape[0]), int(arr.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = int(arr.shape[1] * channels * dtype.itemsize)
    msg.data = arr.tobytes()
    return msg


def camera_info_to_model(msg: CameraInfo) -> CameraModel:
    k = [float(v) for v in msg.k]
    if not any(k):
        raise MessageConversionError("CameraInfo K is all zero (uncalibrated camera)")
    try:
        return CameraModel(k[0], k[4], k[2], k[5], int(msg.width), int(msg.height),
                           tuple(float(d) for d in msg.d),
                           msg.distortion_model or "plumb_bob")
    except (ValueError, CameraInfoError) as exc:
        raise MessageConversionError(f"invalid CameraInfo: {exc}") from None


def model_to_camera_info(model: CameraModel, stamp: Time, frame_id: str) -> CameraInfo:
    msg = CameraInfo()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.width, msg.height = model.width, model.height
    msg.distortion_model = model.distortion_model
    msg.d = list(model.distortion)
    msg.k = model.K.ravel().tolist()
    msg.r = np.eye(3).ravel().tolist()
    msg.p = np.hstack((model.K, np.zeros((3, 1)))).ravel().tolist()
    return msg


# --- poses and state -------------------------------------------------------------------------

def _finite(values: np.ndarray, what: str) -> np.ndarray:
    if not np.all(np.isfinite(values)):
        raise MessageConversionError(f"non-finite {what}")
    return values


def pose_to_measurement(msg: PoseStamped) -> PoseMeasurement:
    p, q = msg.pose.position, msg.pose.orientation
    quat = _finite(np.array([q.x, q.y, q.z, q.w]), "orientation")
    norm = float(np.linalg.norm(quat))
    if not math.isclose(norm, 1.0, abs_tol=1e-3):
        raise MessageConversionError(f"orientation quaternion has norm {norm:.4f}")
    return PoseMeasurement(stamp_to_s(msg.header.stamp),
                           _finite(np.array([p.x, p.y, p.z]), "position"), quat / norm)


def measurement_to_pose(m: PoseMeasurement, frame_id: str) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = s_to_stamp(m.stamp_s)
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = map(float, m.position_m)
    q = msg.pose.orientation
    q.x, q.y, q.z, q.w = map(float, m.orientation_xyzw)
    return msg


def estimate_to_odometry(est: StateEstimate, frame_id: str, child_frame_id: str) -> Odometry:
    """Odometry with the pose in `frame_id` and the twist in `child_frame_id` (nav_msgs rule)."""
    msg = Odometry()
    msg.header.stamp = s_to_stamp(est.stamp_s)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = map(float, est.position_m)
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = map(
        float, est.orientation_xyzw)
    body_from_world = Rotation.from_quat(est.orientation_xyzw).inv()
    v_body = body_from_world.apply(est.velocity_m_s)
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = map(
        float, v_body)
    pose_cov = np.zeros((6, 6))
    pose_cov[:3, :3] = est.position_cov
    pose_cov[3:, 3:] = np.eye(3) * 1e-4  # orientation is passed through from the mocap
    twist_cov = np.zeros((6, 6))
    r = body_from_world.as_matrix()
    twist_cov[:3, :3] = r @ est.velocity_cov @ r.T
    twist_cov[3:, 3:] = np.eye(3) * 1e6  # angular rate is not estimated
    msg.pose.covariance = pose_cov.ravel().tolist()
    msg.twist.covariance = twist_cov.ravel().tolist()
    return msg


def odometry_to_estimate(msg: Odometry) -> StateEstimate:
    """Odometry -> StateEstimate with the velocity rotated back into the world frame."""
    pose, twist = msg.pose.pose, msg.twist.twist
    quat = _finite(np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z,
                             pose.orientation.w]), "orientation")
    norm = float(np.linalg.norm(quat))
    if norm < 0.5:
        raise MessageConversionError(f"orientation quaternion has norm {norm:.4f}")
    quat = quat / norm
    world_from_body = Rotation.from_quat(quat)
    v_body = _finite(np.array([twist.linear.x, twist.linear.y, twist.linear.z]), "velocity")
    pose_cov = np.array(msg.pose.covariance, float).reshape(6, 6)
    twist_cov = np.array(msg.twist.covariance, float).reshape(6, 6)
    r = world_from_body.as_matrix()
    return StateEstimate(
        stamp_s=stamp_to_s(msg.header.stamp),
        position_m=_finite(np.array([pose.position.x, pose.position.y, pose.position.z]),
                           "position"),
        velocity_m_s=world_from_body.apply(v_body),
        orientation_xyzw=quat,
        position_cov=pose_cov[:3, :3],
        velocity_cov=r @ twist_cov[:3, :3] @ r.T,
    )


# --- commands --------------------------------------------------------------------------------

#: Joy axes layout of the attitude/thrust command (docs/ARCHITECTURE.md, "Command").
COMMAND_AXES = ("roll_rad", "pitch_rad", "yaw_rate_rad_s", "thrust")


def command_to_joy(cmd: AttitudeThrustCommand, frame_id: str = "base_link") -> Joy:
    msg = Joy()
    msg.header.stamp = s_to_stamp(cmd.stamp_s)
    msg.header.frame_id = frame_id
    msg.axes = [float(cmd.roll_rad), float(cmd.pitch_rad), float(cmd.yaw_rate_rad_s),
                float(cmd.thrust)]
    msg.buttons = [1 if cmd.armed else 0]
    return msg


def joy_to_command(msg: Joy) -> AttitudeThrustCommand:
    if len(msg.axes) != len(COMMAND_AXES) or len(msg.buttons) < 1:
        raise MessageConversionError(
            f"command Joy needs {len(COMMAND_AXES)} axes and 1 button, got "
            f"{len(msg.axes)} and {len(msg.buttons)}")
    roll, pitch, yaw_rate, thrust = (float(a) for a in msg.axes)
    cmd = AttitudeThrustCommand(stamp_to_s(msg.header.stamp), roll, pitch, yaw_rate, thrust,
                                bool(msg.buttons[0]))
    if not cmd.is_finite():
        raise MessageConversionError("non-finite command")
    return cmd
