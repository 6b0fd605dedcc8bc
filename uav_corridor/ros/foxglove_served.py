"""What foxglove_bridge serves besides the ROS topics themselves, and its client listener.

- `/tf` (tf2_msgs/TFMessage): world -> base_link from the odometry, so Foxglove's 3D panel
  joins the world frame (odometry, setpoint, markers) to the camera frame of `/tf_static`;
  serialized with rosbags' type store (`bag.tf_static`), as tf2_msgs is not installed here.
- `/foxglove/truth_offset` (JSON): the camera's true normalised offsets `y_r`, `z_r` in the
  corridor (ground-truth pose + camera mount + corridor geometry: what
  `mission.metrics` scores the vision against), for the y_r/z_r plots.

Both are derived in the bridge only while a client subscribes. Foxglove calls the listener
from its own threads: it only records the change and wakes the executor (`ros.wakeup`),
the node does the rest on the executor's thread.
"""

from __future__ import annotations

import json
import re
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
from nav_msgs.msg import Odometry
from scipy.spatial.transform import Rotation

from uav_corridor.bag import tf_static
from uav_corridor.common.corridor import CorridorGeometry

TF_TOPIC = "/tf"
TRUTH_TOPIC = "/foxglove/truth_offset"
#: JSON schema of the truth channel (Foxglove shows its fields in the plot path picker)
TRUTH_SCHEMA = {"type": "object", "properties": {
    "stamp_s": {"type": "number"}, "y_r": {"type": "number"}, "z_r": {"type": "number"},
    "inside": {"type": "boolean"}}}


def odometry_tf(odometry: Odometry) -> bytes:
    """TFMessage CDR of one odometry: header.frame_id -> child_frame_id, at its stamp."""
    p, q = odometry.pose.pose.position, odometry.pose.pose.orientation
    transform = tf_static.StaticTransform(odometry.header.frame_id, odometry.child_frame_id,
                                          (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
    stamp = odometry.header.stamp
    return tf_static.tf_message_cdr([transform], stamp.sec * 1_000_000_000 + stamp.nanosec)


def truth_offset(odometry: Odometry, corridor: CorridorGeometry,
                 camera_offset_m: tuple[float, ...]) -> dict[str, Any]:
    """The camera's (y_r, z_r) in the corridor from a ground-truth odometry (world frame)."""
    p, q = odometry.pose.pose.position, odometry.pose.pose.orientation
    body = Rotation.from_quat([q.x, q.y, q.z, q.w])
    camera = np.array([p.x, p.y, p.z]) + body.apply(np.asarray(camera_offset_m, float))
    y_r, z_r = corridor.normalised_offsets(camera)
    stamp = odometry.header.stamp
    return {"stamp_s": stamp.sec + stamp.nanosec * 1e-9, "y_r": y_r, "z_r": z_r,
            "inside": corridor.inside(camera)}


def truth_json(odometry: Odometry, corridor: CorridorGeometry,
               camera_offset_m: tuple[float, ...]) -> bytes:
    return json.dumps(truth_offset(odometry, corridor, camera_offset_m)).encode()


class Listener:
    """foxglove.ServerListener: counts subscriptions per client and wakes the node."""

    def __init__(self, wake: Callable[[], object]) -> None:
        self._wake = wake
        self._lock = threading.Lock()
        self._subscriptions: dict[int, set[int]] = {}  # client id -> channel ids
        self.new_subscriptions: set[int] = set()  # channel ids subscribed since last look

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self._subscriptions.setdefault(client.id, set()).add(channel.id)
            self.new_subscriptions.add(channel.id)
        self._wake()

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            channels = self._subscriptions.get(client.id, set())
            channels.discard(channel.id)
            if not channels:
                self._subscriptions.pop(client.id, None)
        self._wake()

    @property
    def clients(self) -> int:
        with self._lock:
            return len(self._subscriptions)

    def take_new(self) -> set[int]:
        """Channel ids subscribed since the last call."""
        with self._lock:
            new, self.new_subscriptions = self.new_subscriptions, set()
        return new


def layout_topics(layout: dict[str, Any]) -> set[str]:
    """Every topic a Foxglove layout reads: image and calibration topics, 3D panel topics,
    plot message paths (`/topic.field[0]` -> `/topic`)."""
    topics: set[str] = set()
    for config in layout.get("configById", {}).values():
        image = config.get("imageMode", {})
        topics |= {image[k] for k in ("imageTopic", "calibrationTopic") if image.get(k)}
        topics |= set(config.get("topics", {}))
        for path in config.get("paths", []):
            topics.add(re.match(r"(/[^.\[]+)", path["value"]).group(1))  # type: ignore[union-attr]
    return topics
