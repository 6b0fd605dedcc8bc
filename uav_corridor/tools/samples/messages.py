"""Messages of every type the project publishes, filled with values that vary with an index.

Used to check that recording and replay preserve every type bit for bit (tests), to build
synthetic bags (the `bag` benchmark) and as the list of types the bag layer must support.
The topics are the graph's defaults (`uav_corridor.ros.topics`); the corridor image is a
320x240 perspective drawing of a corridor (floor, ceiling and wall edges, door frames) so
that replayed images carry real line structure.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (
    Point,
    PointStamped,
    PoseStamped,
    QuaternionStamped,
    TwistStamped,
    Vector3Stamped,
)
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, Joy
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

IMAGE_WIDTH, IMAGE_HEIGHT = 320, 240


def stamp(t_ns: int) -> Time:
    sec, nanosec = divmod(t_ns, 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def corridor_image(i: int, width: int = IMAGE_WIDTH, height: int = IMAGE_HEIGHT) -> np.ndarray:
    """A bgr8 corridor seen from inside, drifting sideways with `i` (door frames move by)."""
    import cv2

    img = np.full((height, width, 3), 180, np.uint8)
    vx = width / 2 + 20 * math.sin(i / 30)
    vy = height / 2 + 8 * math.cos(i / 45)
    corners = [(0, 0), (width - 1, 0), (width - 1, height - 1), (0, height - 1)]
    far = [(vx - 30, vy - 22), (vx + 30, vy - 22), (vx + 30, vy + 22), (vx - 30, vy + 22)]
    for (x0, y0), (x1, y1) in zip(corners, far, strict=True):
        cv2.line(img, (int(x0), int(y0)), (int(x1), int(y1)), (40, 40, 40), 2)
    cv2.rectangle(img, (int(far[0][0]), int(far[0][1])), (int(far[2][0]), int(far[2][1])),
                  (60, 60, 60), 2)
    for k in range(4):  # door frames on both walls, sliding towards the camera with i
        depth = ((k / 4 + i / 120) % 1.0) * 0.9 + 0.05
        for top, bottom in ((0, 3), (1, 2)):
            (xt, yt), (_, yb) = corners[top], corners[bottom]
            (ft_x, ft_y), (_, fb_y) = far[top], far[bottom]
            x = int(xt + (ft_x - xt) * depth)
            cv2.line(img, (x, int(yt + (ft_y - yt) * depth)),
                     (x, int(yb + (fb_y - yb) * depth)), (90, 70, 50), 2)
    return img


def image_message(i: int, t_ns: int, frame_id: str = "camera_optical_frame") -> Image:
    arr = corridor_image(i)
    msg = Image()
    msg.header.stamp = stamp(t_ns)
    msg.header.frame_id = frame_id
    msg.height, msg.width = arr.shape[:2]
    msg.encoding, msg.is_bigendian, msg.step = "bgr8", 0, arr.shape[1] * 3
    msg.data = arr.tobytes()
    return msg


def camera_info_message(t_ns: int) -> CameraInfo:
    msg = CameraInfo()
    msg.header.stamp = stamp(t_ns)
    msg.header.frame_id = "camera_optical_frame"
    msg.width, msg.height = IMAGE_WIDTH, IMAGE_HEIGHT
    msg.distortion_model = "plumb_bob"
    msg.d = [-0.1, 0.01, 0.0, 0.0, 0.0]
    msg.k = [260.0, 0.0, 160.0, 0.0, 260.0, 120.0, 0.0, 0.0, 1.0]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [260.0, 0.0, 160.0, 0.0, 0.0, 260.0, 120.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg


def pose_message(i: int, t_ns: int, frame_id: str = "world") -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = stamp(t_ns)
    msg.header.frame_id = frame_id
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = 0.01 * i, 0.2 * math.sin(i / 50), 1.0 + 0.05 * math.cos(i / 70)
    yaw = 0.01 * i
    q.z, q.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return msg


def _markers(i: int, t_ns: int) -> MarkerArray:
    marker = Marker()
    marker.header.stamp = stamp(t_ns)
    marker.header.frame_id = "camera_optical_frame"
    marker.ns, marker.id, marker.type = "vertical", i % 3, Marker.LINE_LIST
    marker.scale.x = 1.5
    marker.color.r, marker.color.a = 1.0, 1.0
    marker.points = [Point(x=float(i + k), y=float(2 * k), z=0.0) for k in range(4)]
    return MarkerArray(markers=[marker, Marker(action=Marker.DELETEALL)])


def _diagnostics(i: int, t_ns: int) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = stamp(t_ns)
    msg.status = [DiagnosticStatus(level=bytes([i % 3]), name="bag_recorder",
                                   message=f"status {i}", hardware_id="/bag_recorder",
                                   values=[KeyValue(key="written", value=str(i))])]
    return msg


def _odometry(i: int, t_ns: int) -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp(t_ns)
    msg.header.frame_id, msg.child_frame_id = "world", "base_link"
    msg.pose.pose = pose_message(i, t_ns).pose
    msg.twist.twist.linear.x = 0.5 + 0.001 * i
    msg.pose.covariance = [float(k == i % 36) for k in range(36)]
    return msg


def project_messages(i: int, t_ns: int) -> dict[str, Any]:
    """One message per topic of the graph (ARCHITECTURE.md), all stamped `t_ns`."""
    def stamped(cls: type, frame_id: str, **values: float) -> Any:
        msg = cls()
        msg.header.stamp = stamp(t_ns)
        msg.header.frame_id = frame_id
        target = msg.point if cls is PointStamped else (
            msg.vector if cls is Vector3Stamped else msg.quaternion)
        for key, value in values.items():
            setattr(target, key, value)
        return msg

    twist = TwistStamped()
    twist.header.stamp, twist.header.frame_id = stamp(t_ns), "world"
    twist.twist.linear.y = -0.1 * i
    joy = Joy()
    joy.header.stamp, joy.header.frame_id = stamp(t_ns), "base_link"
    joy.axes = [0.01 * i, -0.02, 0.1, 0.55]
    joy.buttons = [i % 2]
    path = Path()
    path.header.stamp, path.header.frame_id = stamp(t_ns), "world"
    path.poses = [pose_message(i + k, t_ns) for k in range(3)]
    return {
        "/camera/image_raw": image_message(i, t_ns),
        "/camera/camera_info": camera_info_message(t_ns),
        "/vision/segments": _markers(i, t_ns),
        "/vision/vanishing_point": stamped(PointStamped, "camera_optical_frame",
                                           x=160.0 + i, y=120.5, z=0.0),
        "/vision/rotation": stamped(QuaternionStamped, "camera_optical_frame",
                                    x=0.0, y=0.0, z=math.sin(i / 100), w=math.cos(i / 100)),
        "/vision/corridor_pose": pose_message(i, t_ns, "corridor"),
        "/vision/corridor_offset": stamped(Vector3Stamped, "corridor", x=0.0, y=0.1 * i,
                                           z=-0.05),
        "/mocap/uav/pose": pose_message(i, t_ns),
        "/state/odometry": _odometry(i, t_ns),
        "/state/velocity_fd": twist,
        "/cmd/attitude_thrust": joy,
        "/controller/path": path,
        "/controller/phase": String(data=f"phase {i}"),
        "/diagnostics": _diagnostics(i, t_ns),
        "/clock": Clock(clock=stamp(t_ns)),
    }


def write_foreign_bag(path: Any, rounds: int = 3, t0_ns: int = 1_704_067_200_000_000_000
                      ) -> None:
    """An MCAP file as another lab might send it: a PoseStamped topic `/pose`, a topic of a
    type this machine does not have (`/thing`, lab_msgs/msg/Thing) and a protobuf channel
    (`/proto`). Readers must play `/pose` and skip the other two with a warning."""
    from mcap.writer import Writer as McapWriter
    from rclpy.serialization import serialize_message

    from uav_corridor.bag.definitions import message_definition

    with open(path, "wb") as f:
        writer = McapWriter(f)
        writer.start(profile="ros2", library="foreign")
        pose_type = "geometry_msgs/msg/PoseStamped"
        schemas = [writer.register_schema(pose_type, "ros2msg",
                                          message_definition(pose_type).encode()),
                   writer.register_schema("lab_msgs/msg/Thing", "ros2msg", b"int32 x\n"),
                   writer.register_schema("lab.Thing", "protobuf", b"\x00")]
        channels = [writer.register_channel(topic, encoding, schema) for topic, encoding, schema
                    in zip(("/pose", "/thing", "/proto"), ("cdr", "cdr", "protobuf"), schemas,
                           strict=True)]
        for i in range(rounds):
            t_ns = t0_ns + i * 10_000_000
            writer.add_message(channels[0], t_ns, serialize_message(pose_message(i, t_ns)), t_ns)
            for channel in channels[1:]:
                writer.add_message(channel, t_ns, b"\x00\x01\x00\x00\x05\x00\x00\x00", t_ns)
        writer.finish()
