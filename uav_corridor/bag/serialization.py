"""CDR bytes <-> ROS message objects: the bag layer's one use of rclpy.

Everything else in `bag/` handles bytes, type names and definitions; only these two
functions touch rclpy (its C serializer, without any DDS), imported lazily so that reading
metadata or raw records never loads it. test/test_layers.py names this module as the single
exception to the rule that the core does not import rclpy.
"""

from __future__ import annotations

from typing import Any


def serialize(message: Any) -> bytes:
    """A message object as CDR bytes (what DDS puts on the wire and rosbag2 stores)."""
    from rclpy.serialization import serialize_message

    return serialize_message(message)


def deserialize(data: bytes, message_class: type) -> Any:
    """CDR bytes as an object of `message_class`; raises what rclpy raises on bad bytes."""
    from rclpy.serialization import deserialize_message

    return deserialize_message(data, message_class)
