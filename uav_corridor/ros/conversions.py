"""The one place where ROS messages become core types and back.

Everything else in the ROS layer calls these; the core never sees a message. Conversions of
outside data raise `MessageConversionError` (a ValueError) with a clear reason, which the
nodes count and log instead of crashing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import (
    Point,
    PointStamped,
    PoseStamped,
    QuaternionStamped,
    TwistStamped,
    Vector3Stamped,
)
from nav_msgs.msg import Odometry, Path
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image, Joy
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from uav_corridor.control.command import AttitudeThrustCommand
from uav_corridor.control.reference import Setpoint
from uav_corridor.estimation.types import (
    CorridorOffsetMeasurement,
    PoseMeasurement,
    StateEstimate,
)
from uav_corridor.sim.types import ContactEvent, GroundTruth
from uav_corridor.vision.camera import CameraInfoError, CameraModel
from uav_corridor.vision.types import PrincipalLine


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


def _odometry(stamp_s: float, frame_id: str, child_frame_id: str, position_m: np.ndarray,
              orientation_xyzw: np.ndarray, velocity_m_s: np.ndarray) -> tuple[Odometry,
                                                                             np.ndarray]:
    """Odometry with the pose in `frame_id` and the world-frame velocity rotated into
    `child_frame_id` (the nav_msgs rule); also returns the body <- world rotation matrix."""
    msg = Odometry()
    msg.header.stamp = s_to_stamp(stamp_s)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = map(float, position_m)
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = map(
        float, orientation_xyzw)
    r = Rotation.from_quat(orientation_xyzw).as_matrix().T  # one call: runs per mocap pose
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = map(
        float, r @ np.asarray(velocity_m_s, float))
    return msg, r


def estimate_to_odometry(est: StateEstimate, frame_id: str, child_frame_id: str) -> Odometry:
    """Odometry with the pose in `frame_id` and the twist in `child_frame_id` (nav_msgs rule)."""
    msg, r = _odometry(est.stamp_s, frame_id, child_frame_id, est.position_m,
                       est.orientation_xyzw, est.velocity_m_s)
    pose_cov = np.zeros((6, 6))
    pose_cov[:3, :3] = est.position_cov
    pose_cov[3:, 3:] = np.eye(3) * 1e-4  # orientation is passed through from the mocap
    twist_cov = np.zeros((6, 6))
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


# --- position controller inputs (goal, path, corridor offset) --------------------------------

def goal_to_point(msg: PoseStamped) -> tuple[tuple[float, float, float], float | None]:
    """Hover goal -> (world point, yaw or None when the orientation is unset/invalid)."""
    p, q = msg.pose.position, msg.pose.orientation
    point = _finite(np.array([p.x, p.y, p.z]), "goal position")
    quat = np.array([q.x, q.y, q.z, q.w])
    yaw = None
    if np.all(np.isfinite(quat)) and abs(float(np.linalg.norm(quat)) - 1.0) < 1e-3:
        x, y, z, w = (float(v) for v in quat)
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (float(point[0]), float(point[1]), float(point[2])), yaw


def path_to_waypoints(msg: Path) -> list[tuple[float, float, float]]:
    """nav_msgs/Path -> world waypoints (orientations are not used)."""
    points = []
    for i, pose in enumerate(msg.poses):
        p = pose.pose.position
        v = _finite(np.array([p.x, p.y, p.z]), f"path pose {i}")
        points.append((float(v[0]), float(v[1]), float(v[2])))
    if not points:
        raise MessageConversionError("path has no poses")
    return points


def waypoints_to_path(waypoints: Sequence[tuple[float, float, float]], stamp_s: float,
                      frame_id: str = "world") -> Path:
    """World waypoints -> nav_msgs/Path (identity orientations), the inverse of
    `path_to_waypoints`."""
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


def odometry_to_state_tuple(msg: Odometry) -> tuple[float, tuple[float, float, float],
                                                     tuple[float, float, float],
                                                     tuple[float, float, float, float]]:
    """Odometry -> (stamp_s, position, world-frame velocity, quaternion xyzw) in plain floats.

    The same result as `odometry_to_estimate` without numpy/scipy (about 5 us instead of 85:
    it runs on every odometry message of the 200 Hz controller). Raises on non-finite values.
    """
    pose, twist = msg.pose.pose, msg.twist.twist
    o, p, v = pose.orientation, pose.position, twist.linear
    values = (o.x, o.y, o.z, o.w, p.x, p.y, p.z, v.x, v.y, v.z)
    if not all(math.isfinite(x) for x in values):
        raise MessageConversionError("non-finite odometry")
    norm = math.sqrt(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w)
    if norm < 0.5:
        raise MessageConversionError(f"orientation quaternion has norm {norm:.4f}")
    x, y, z, w = o.x / norm, o.y / norm, o.z / norm, o.w / norm
    # v_world = R(q) v_body, R from the unit quaternion
    vx = (1 - 2 * (y * y + z * z)) * v.x + 2 * (x * y - w * z) * v.y + 2 * (x * z + w * y) * v.z
    vy = 2 * (x * y + w * z) * v.x + (1 - 2 * (x * x + z * z)) * v.y + 2 * (y * z - w * x) * v.z
    vz = 2 * (x * z - w * y) * v.x + 2 * (y * z + w * x) * v.y + (1 - 2 * (x * x + y * y)) * v.z
    return stamp_to_s(msg.header.stamp), (p.x, p.y, p.z), (vx, vy, vz), (x, y, z, w)


def corridor_offset_to_tuple(msg: Vector3Stamped) -> tuple[float, float, float]:
    """geometry_msgs/Vector3Stamped (y = y_r, z = z_r) -> (y_r, z_r, stamp_s)."""
    v = msg.vector
    y_r, z_r = _finite(np.array([v.y, v.z]), "corridor offset")
    return float(y_r), float(z_r), stamp_to_s(msg.header.stamp)


# --- velocity_observer (estimation) ----------------------------------------------------------

def corridor_offset_to_measurement(msg: Vector3Stamped) -> CorridorOffsetMeasurement:
    """geometry_msgs/Vector3Stamped (y = y_r, z = z_r) -> CorridorOffsetMeasurement."""
    y_r, z_r, stamp_s = corridor_offset_to_tuple(msg)
    return CorridorOffsetMeasurement(stamp_s, y_r, z_r)


def velocity_to_twist(stamp_s: float, velocity_m_s: np.ndarray, frame_id: str) -> TwistStamped:
    """A linear velocity (3,) in `frame_id` as TwistStamped (angular left zero)."""
    msg = TwistStamped()
    msg.header.stamp = s_to_stamp(stamp_s)
    msg.header.frame_id = frame_id
    lin = msg.twist.linear
    lin.x, lin.y, lin.z = (float(v) for v in velocity_m_s)
    return msg


# --- vision pipeline: segments, vanishing point, rotation, corridor pose ---------------------
# (camera_node / vanishing_point_node / corridor_pose_node; docs/ARCHITECTURE.md "Vision".)
# Segment and line end points travel as points on the z = 1 m plane of the camera optical
# frame (normalised undistorted coordinates), so RViz/Foxglove draw them in the camera frame;
# the camera model turns them back into undistorted pixels.

#: /vision/segments marker namespace of each SegmentClass value (VERTICAL, HORIZONTAL, DIAGONAL)
SEGMENT_NAMESPACES = ("vertical", "horizontal", "diagonal")
_SEGMENT_RGB = ((0.1, 0.5, 1.0), (0.1, 0.9, 0.1), (1.0, 0.2, 0.1))
PRINCIPAL_LINES_NAMESPACE = "principal_lines"
#: marker line width on the z = 1 m plane (about 1 px at f = 200 px)
MARKER_LINE_WIDTH = 0.005

_VISION_ENCODINGS = {"mono8", "bgr8", "rgb8", "bgra8", "rgba8"}


def image_to_vision_array(msg: Image) -> np.ndarray:
    """An Image for the vision pipeline: HxW mono8 or HxWx3 BGR uint8 (views when possible)."""
    if msg.encoding not in _VISION_ENCODINGS:
        raise MessageConversionError(
            f"image encoding '{msg.encoding}' is not supported by the vision pipeline "
            f"(one of {sorted(_VISION_ENCODINGS)})")
    arr = image_to_array(msg)
    if msg.encoding == "rgb8":
        return arr[:, :, ::-1]
    if msg.encoding in ("bgra8", "rgba8"):
        return arr[:, :, 2::-1] if msg.encoding == "rgba8" else arr[:, :, :3]
    return arr


def _line_marker(header: Header, ns: str, marker_id: int, rgb: tuple[float, float, float],
                 points_xy: np.ndarray) -> Marker:
    """A LINE_LIST marker through consecutive point pairs of (2M, 2) z = 1 coordinates."""
    marker = Marker(header=header, ns=ns, id=marker_id, type=Marker.LINE_LIST,
                    action=Marker.ADD)
    marker.pose.orientation.w = 1.0
    marker.scale.x = MARKER_LINE_WIDTH
    marker.color.r, marker.color.g, marker.color.b = rgb
    marker.color.a = 1.0
    marker.points = [Point(x=x, y=y, z=1.0) for x, y in points_xy.tolist()]
    return marker


def segments_to_markers(lines_px: np.ndarray, labels: np.ndarray, camera: CameraModel,
                        header: Header) -> MarkerArray:
    """(N, 4) undistorted pixel segments + (N,) SegmentClass labels -> MarkerArray.

    One LINE_LIST marker per class (ns "vertical"/"horizontal"/"diagonal", id = class value,
    always all three, possibly empty), points on the z = 1 m plane, header = the image's.
    """
    lines = np.asarray(lines_px, float).reshape(-1, 4)
    labels = np.asarray(labels).reshape(-1)
    if len(labels) != len(lines):
        raise MessageConversionError(f"{len(lines)} segments but {len(labels)} labels")
    points = camera.normalise(lines.reshape(-1, 2)).reshape(-1, 4)
    return MarkerArray(markers=[
        _line_marker(header, ns, cls, _SEGMENT_RGB[cls], points[labels == cls].reshape(-1, 2))
        for cls, ns in enumerate(SEGMENT_NAMESPACES)])


def _marker_points(marker: Marker) -> np.ndarray:
    """(2M, 2) x, y of a LINE_LIST marker's points, checked to lie on the z = 1 plane."""
    if marker.type != Marker.LINE_LIST:
        raise MessageConversionError(f"marker '{marker.ns}' is not a LINE_LIST")
    pts = np.array([(p.x, p.y, p.z) for p in marker.points], float).reshape(-1, 3)
    if len(pts) % 2:
        raise MessageConversionError(f"marker '{marker.ns}' has an odd number of points")
    _finite(pts, f"points in marker '{marker.ns}'")
    if len(pts) and np.abs(pts[:, 2] - 1.0).max() > 1e-6:
        raise MessageConversionError(f"marker '{marker.ns}' points are not on the z = 1 plane")
    return pts[:, :2]


def markers_to_segments(msg: MarkerArray, camera: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """/vision/segments MarkerArray -> (N, 4) undistorted pixel segments and (N,) int8 labels."""
    lines, labels = [np.zeros((0, 4))], [np.zeros(0, np.int8)]
    for marker in msg.markers:
        if marker.ns not in SEGMENT_NAMESPACES:
            raise MessageConversionError(f"unknown segment marker namespace '{marker.ns}'")
        pts = _marker_points(marker)
        lines.append(camera.denormalise(pts).reshape(-1, 4))
        labels.append(np.full(len(pts) // 2, SEGMENT_NAMESPACES.index(marker.ns), np.int8))
    return np.concatenate(lines), np.concatenate(labels)


def vanishing_point_to_msg(vp_px: tuple[float, float], header: Header) -> PointStamped:
    """Finite VP (u, v) pixels -> PointStamped (x = u, y = v, z = 0)."""
    msg = PointStamped(header=header)
    msg.point.x, msg.point.y = float(vp_px[0]), float(vp_px[1])
    return msg


def msg_to_vanishing_point(msg: PointStamped) -> tuple[float, float]:
    p = msg.point
    u, v = _finite(np.array([p.x, p.y]), "vanishing point")
    return float(u), float(v)


def rotation_to_msg(rotation: np.ndarray, header: Header) -> QuaternionStamped:
    """R_c_from_k (3x3) -> QuaternionStamped (x, y, z, w) in the camera optical frame."""
    x, y, z, w = Rotation.from_matrix(_finite(np.asarray(rotation, float), "rotation")).as_quat()
    msg = QuaternionStamped(header=header)
    q = msg.quaternion
    q.x, q.y, q.z, q.w = float(x), float(y), float(z), float(w)
    return msg


def msg_to_rotation(msg: QuaternionStamped) -> np.ndarray:
    """QuaternionStamped -> 3x3 R_c_from_k; the quaternion must have unit norm."""
    q = msg.quaternion
    quat = _finite(np.array([q.x, q.y, q.z, q.w]), "rotation quaternion")
    norm = float(np.linalg.norm(quat))
    if not math.isclose(norm, 1.0, abs_tol=1e-3):
        raise MessageConversionError(f"rotation quaternion has norm {norm:.4f}")
    return Rotation.from_quat(quat / norm).as_matrix()


def principal_lines_to_markers(lines: tuple[PrincipalLine | None, ...], camera: CameraModel,
                               header: Header) -> MarkerArray:
    """The four principal lines (PrincipalLine or None, by Quadrant) -> MarkerArray.

    Marker ns "principal_lines", id = quadrant: a 2-point LINE_LIST on the z = 1 plane, or a
    DELETE when that quadrant has no line in this frame.
    """
    markers = []
    for quadrant, line in enumerate(lines):
        if line is None:
            markers.append(Marker(header=header, ns=PRINCIPAL_LINES_NAMESPACE, id=quadrant,
                                  action=Marker.DELETE))
            continue
        points = camera.normalise(np.array(line.points_px, float))
        markers.append(_line_marker(header, PRINCIPAL_LINES_NAMESPACE, quadrant,
                                    (1.0, 0.85, 0.0), points))
    return MarkerArray(markers=markers)


def corridor_pose_to_msg(position: tuple[float, float, float], rotation: np.ndarray,
                         stamp: Time, frame_id: str) -> PoseStamped:
    """Camera pose in the corridor frame: position and orientation R_k_from_c = R_c_from_k^T
    (the camera optical frame's axes in the corridor frame)."""
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    p = msg.pose.position
    p.x, p.y, p.z = (float(v) for v in _finite(np.asarray(position, float), "position"))
    x, y, z, w = Rotation.from_matrix(np.asarray(rotation, float).T).as_quat()
    q = msg.pose.orientation
    q.x, q.y, q.z, q.w = float(x), float(y), float(z), float(w)
    return msg


def corridor_offset_to_msg(lateral: float, vertical: float, stamp: Time,
                           frame_id: str) -> Vector3Stamped:
    """Normalised offsets -> Vector3Stamped (x = 0 unused, y = y_r, z = z_r)."""

    msg = Vector3Stamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.vector.y, msg.vector.z = (float(v) for v in _finite(np.array([lateral, vertical]),
                                                            "offsets"))
    return msg


# --- simulator (sim_node) ----------------------------------------------------------------------



def ground_truth_to_odometry(truth: GroundTruth, frame_id: str = "world",
                             child_frame_id: str = "base_link") -> Odometry:
    """`sim.types.GroundTruth` -> Odometry: pose in `frame_id`, twist (linear and angular) in
    `child_frame_id` as nav_msgs requires; covariances zero (it is the truth)."""
    msg, _ = _odometry(truth.stamp_s, frame_id, child_frame_id, truth.position_m,
                       truth.orientation_xyzw, truth.velocity_m_s)
    twist = msg.twist.twist
    twist.angular.x, twist.angular.y, twist.angular.z = map(float, truth.angular_velocity_rad_s)
    return msg


def contact_to_point(event: ContactEvent, frame_id: str = "world") -> PointStamped:
    """`sim.types.ContactEvent` -> PointStamped at the contact point."""
    msg = PointStamped()
    msg.header.stamp = s_to_stamp(event.stamp_s)
    msg.header.frame_id = frame_id
    msg.point.x, msg.point.y, msg.point.z = map(float, event.position_m)
    return msg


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
