"""Fixed transforms as a real `/tf_static` (tf2_msgs/msg/TFMessage) without tf2_msgs.

No tf2 package installs from PyPI, so rclpy cannot publish a TFMessage here; but a bag and
the Foxglove bridge only carry CDR bytes and a schema, and the `rosbags` type store knows
tf2_msgs/msg/TFMessage (its Jazzy store, with the RIHS01 hash) and serializes it. So the
recorder writes the camera mount into every bag as one latched /tf_static message, and
`foxglove_bridge` serves it, and Foxglove, RViz or `ros2 bag play` on a full ROS install
(where tf2_msgs exists) see the camera frame under base_link. docs/bags.md, "Frames".

A transform text is `parent child x y z qx qy qz qw` (metres, unit quaternion), the order of
`ros2 run tf2_ros static_transform_publisher`'s arguments.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

from uav_corridor.bag.errors import BagConfigError

TOPIC = "/tf_static"
TYPE_NAME = "tf2_msgs/msg/TFMessage"
#: rosbag2 / rclcpp's tf_static QoS: reliable, transient local, keep last 1
QOS_YAML = ("- history: keep_last\n  depth: 1\n  reliability: reliable\n"
            "  durability: transient_local\n  deadline:\n    sec: 0\n    nsec: 0\n"
            "  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: automatic\n"
            "  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n"
            "  avoid_ros_namespace_conventions: false\n")


@dataclass(frozen=True)
class StaticTransform:
    """child frame's pose in the parent frame: p_parent = R(q) p_child + t."""

    parent_frame: str
    child_frame: str
    translation_m: tuple[float, float, float]
    rotation_xyzw: tuple[float, float, float, float]

    def text(self) -> str:
        numbers = (*self.translation_m, *self.rotation_xyzw)
        return " ".join([self.parent_frame, self.child_frame, *(f"{v:.9g}" for v in numbers)])


def parse_transform(text: str) -> StaticTransform:
    """`parent child x y z qx qy qz qw`; raises BagConfigError when malformed."""
    parts = text.split()
    if len(parts) != 9:
        raise BagConfigError(f"static transform '{text}' is not 'parent child x y z qx qy qz "
                             "qw'")
    try:
        values = [float(v) for v in parts[2:]]
    except ValueError:
        raise BagConfigError(f"static transform '{text}' has a non-number") from None
    norm = math.sqrt(sum(v * v for v in values[3:]))
    if not all(math.isfinite(v) for v in values) or abs(norm - 1.0) > 1e-3:
        raise BagConfigError(f"static transform '{text}': the quaternion must be finite and of "
                             f"norm 1 (is {norm:.4f})")
    x, y, z, qx, qy, qz, qw = values
    return StaticTransform(parts[0], parts[1], (x, y, z), (qx, qy, qz, qw))


@cache
def _store() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def definition() -> str:
    """The ros2msg schema text of TFMessage (rosbags' generated layout, dependencies after
    80 `=` lines like rosbag2's; comments are not kept)."""
    return str(_store().generate_msgdef(TYPE_NAME, ros_version=2)[0])


def type_hash() -> str:
    return str(_store().hash_rihs01(TYPE_NAME))


def tf_message_cdr(transforms: Sequence[StaticTransform], stamp_ns: int) -> bytes:
    """One TFMessage with every transform, header stamps `stamp_ns`, as CDR bytes."""
    types = _store().types
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)

    def stamped(t: StaticTransform) -> Any:
        return types["geometry_msgs/msg/TransformStamped"](
            header=types["std_msgs/msg/Header"](
                stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
                frame_id=t.parent_frame),
            child_frame_id=t.child_frame,
            transform=types["geometry_msgs/msg/Transform"](
                translation=types["geometry_msgs/msg/Vector3"](*t.translation_m),
                rotation=types["geometry_msgs/msg/Quaternion"](*t.rotation_xyzw)))

    message = types[TYPE_NAME](transforms=[stamped(t) for t in transforms])
    return bytes(_store().serialize_cdr(message, TYPE_NAME))


def read_tf_message(data: bytes) -> list[StaticTransform]:
    """The transforms of TFMessage CDR bytes (for tests and tools)."""
    message = _store().deserialize_cdr(data, TYPE_NAME)
    return [StaticTransform(t.header.frame_id, t.child_frame_id,
                            (t.transform.translation.x, t.transform.translation.y,
                             t.transform.translation.z),
                            (t.transform.rotation.x, t.transform.rotation.y,
                             t.transform.rotation.z, t.transform.rotation.w))
            for t in message.transforms]
