"""corridor_pose_node's temporal gate (issue 14): a door passes the camera, z_r does not jump.

The sequence: a cluttered corridor (vision.clutter, seed 6: 2 m x 2.5 m, a door on the right
wall at x = 4.1-5.0 m), the camera high and to the right (y_r = -0.3, z_r = 0.8: the door tops
are below it, in the floor quadrants) moving from x = 0.5 m to 6.25 m in 0.25 m steps at
15 Hz, past the door. Stage 1 (the library's estimate_rotation, as vanishing_point_node
would) is published frame by frame to the node under test. Frames alone: one is 0.12 off in
z_r, four are not confident enough; the gated node publishes all 24 within 0.05 (measured: all
within 0.013 of the truth, docs/vision.md).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, QuaternionStamped, Vector3Stamped
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.stamps import s_to_stamp, stamp_to_s
from uav_corridor.ros.conversions.vision import (
    rotation_to_quaternion,
    segments_to_cloud,
    vanishing_point_to_point,
)
from uav_corridor.ros.corridor_pose_node import CorridorPoseNode
from uav_corridor.ros.testing import node_parameters
from uav_corridor.util.paths import config_file
from uav_corridor.vision import CorridorEstimator, RotationResult
from uav_corridor.vision.clutter import random_clutter
from uav_corridor.vision.synthetic import CorridorScene, render_corridor

RATE_HZ = 15.0
Y_R, Z_R = -0.3, 0.8
#: a jump: a published z_r this far from the truth, or from the previous one
JUMP = 0.05


def door_scene() -> CorridorScene:
    seed = 6
    clutter = random_clutter(np.random.default_rng(seed), 2.0, 2.5, 20.0, 0.5, seed)
    return CorridorScene(width_m=2.0, height_m=2.5, length_m=20.0, clutter=clutter,
                         seed=seed)


@pytest.fixture(scope="module")
def sequence() -> tuple[CameraModel, list[tuple[RotationResult, float, float]]]:
    """Stage-1 results of every frame with the truth (y_r, z_r); rendered once."""
    camera = CameraModel.load(config_file("camera.yaml"))
    estimator = CorridorEstimator(camera)
    scene = door_scene()
    frames = []
    for k, x_m in enumerate(np.arange(0.5, 6.3, 0.25)):
        frame = render_corridor(camera, x_m=float(x_m), y_m=Y_R * 1.0, z_m=Z_R * 1.25,
                                roll_rad=0.02, pitch_rad=-0.03, yaw_rad=0.05, scene=scene,
                                noise="low", seed=k)
        frames.append((estimator.estimate_rotation(frame.image), frame.lateral,
                       frame.vertical))
    return camera, frames


def test_the_scene_has_a_door_beside_the_path() -> None:
    doors = [d for d in door_scene().clutter.doors if 0.5 < d.x_m < 6.25]
    assert doors and all(d.side == -1 for d in doors)


def test_one_frame_alone_jumps_at_the_door(sequence) -> None:
    """Without the gate the library is fooled on one frame (and unsure on others): what the
    gate is for (if this stops failing, the sequence no longer exercises the gate)."""
    camera, frames = sequence
    estimator = CorridorEstimator(camera)
    errors = []
    for first, _, vertical in frames:
        result = estimator.estimate_pose(first.segment_set, first.vanishing_point,
                                         first.rotation)
        if result.ok:
            errors.append(abs(result.vertical - vertical))
    assert max(errors) > 0.1
    assert np.median(errors) < 0.03
    assert len(errors) <= len(frames) - 3


def play(context: Any, executor: Any, spin_until: Callable[..., bool], frames: list,
         **overrides: object) -> tuple[CorridorPoseNode, list[tuple[float, float]]]:
    """Publish each frame's stage-1 outputs, one frame after the other; returns the node and
    the (stamp, z_r) it published."""
    node = CorridorPoseNode(context=context, parameter_overrides=node_parameters(
        "corridor_pose_node", **overrides))
    source = Node("stage_one", context=context)
    for n in (node, source):
        executor.add_node(n)
    pubs = (source.create_publisher(PointCloud2, topics.SEGMENTS, qos.STATE),
            source.create_publisher(PointStamped, topics.VANISHING_POINT, qos.STATE),
            source.create_publisher(QuaternionStamped, topics.ROTATION, qos.STATE))
    received: list[tuple[float, float]] = []
    source.create_subscription(
        Vector3Stamped, topics.CORRIDOR_OFFSET,
        lambda m: received.append((stamp_to_s(m.header.stamp), m.vector.z)), qos.STATE)
    assert spin_until(lambda: all(p.get_subscription_count() for p in pubs), 20)
    counters = node.diagnostics.health.counters
    for k, (first, _, _) in enumerate(frames):
        header = Header(frame_id="camera_optical_frame", stamp=s_to_stamp(1.0 + k / RATE_HZ))
        pubs[0].publish(segments_to_cloud(first.segment_set, header))
        pubs[1].publish(vanishing_point_to_point(first.vanishing_point, header))
        pubs[2].publish(rotation_to_quaternion(first.rotation, header))
        # one frame at a time: wait until the node has taken it (and published, if ok)
        assert spin_until(lambda k=k: counters["paired"] == k + 1, 30)
        assert spin_until(lambda k=k: counters["processed"] == len(received), 10)
    return node, received


def jumps(received: list[tuple[float, float]], truth: dict[float, float]) -> list[float]:
    """|z_r - truth| of each published frame, and |change| between consecutive ones."""
    values = [z for _, z in received]
    off = [abs(z - truth[round(t, 3)]) for t, z in received]
    return off + [abs(b - a) for a, b in itertools.pairwise(values)]


def truth_by_stamp(frames: list) -> dict[float, float]:
    return {round(1.0 + k / RATE_HZ, 3): vertical for k, (_, _, vertical) in enumerate(frames)}


def test_the_gated_node_holds_z_r_while_the_door_passes(
        ros_context: Any, executor: Any, spin_until: Callable[..., bool], sequence) -> None:
    _, frames = sequence
    node, received = play(ros_context, executor, spin_until, frames)
    assert len(received) >= 0.9 * len(frames)
    assert max(jumps(received, truth_by_stamp(frames))) < JUMP
    counters = node.diagnostics.health.counters
    assert counters["track started"] == 1 and counters["track lost"] == 0
    assert node.status_values()["track"] == "tracking"


def test_without_the_gate_the_node_publishes_the_jump(
        ros_context: Any, executor: Any, spin_until: Callable[..., bool], sequence) -> None:
    _, frames = sequence
    node, received = play(ros_context, executor, spin_until, frames,
                          tracking__enabled=False)
    assert max(jumps(received, truth_by_stamp(frames))) > 0.1
    assert len(received) <= len(frames) - 3
    assert node.diagnostics.health.counters["track started"] == 0
    assert math.isfinite(received[0][1])
