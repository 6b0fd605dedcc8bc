"""visual_odometry_node in-process on the simulator's rendered corridor: images, the vision's
rotation and offsets in (some frames without offsets, one with a bad image), the distance
travelled, base_link's lateral/vertical position and attitude out; diagnostics counted."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.image import array_to_image, model_to_camera_info
from uav_corridor.ros.conversions.stamps import s_to_stamp, stamp_to_s
from uav_corridor.ros.conversions.vector import offset_to_vector3
from uav_corridor.ros.conversions.vision import rotation_to_quaternion
from uav_corridor.ros.conversions.vision_odometry import msg_to_vision_odometry
from uav_corridor.ros.testing import node_parameters
from uav_corridor.ros.visual_odometry_node import VisualOdometryNode
from uav_corridor.vision.mounting import CameraExtrinsics

CORRIDOR = CorridorGeometry()
T0 = 50.0


@pytest.fixture(scope="module")
def frames() -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
    """(t, BGR image, R_c_from_k, base_link (x, y, z) in the corridor) at 10 Hz, 0.4 m/s."""
    from uav_corridor.sim.camera import CameraMount, Renderer, load_camera_model
    from uav_corridor.sim.world import DecorConfig, RoomConfig, build_world_spec

    renderer = Renderer(build_world_spec(CORRIDOR, RoomConfig(), DecorConfig()),
                        load_camera_model(""))
    mount, out = CameraMount(), []
    try:
        for k in range(30):
            t = T0 + 0.1 * k
            base = np.array([0.6 + 0.04 * k, -0.2, 0.1])
            q = Rotation.from_euler("ZYX", [0.03, 0.02 * math.sin(k), 0.01]).as_quat()
            image = renderer.render(mount, tuple(CORRIDOR.to_world(base)), tuple(q))
            r_ck = (Rotation.from_quat(q).as_matrix() @ mount.body_from_optical()).T
            out.append((t, image, r_ck, base))
    finally:
        renderer.close()
    return out


def test_the_odometry_follows_the_vehicle_along_the_corridor(
        ros_context: Any, executor: Any, spin_until: Callable[..., bool],
        frames: list) -> None:
    import rclpy

    from uav_corridor.sim.camera import load_camera_model

    node = VisualOdometryNode(context=ros_context, parameter_overrides=node_parameters(
        "visual_odometry_node"))
    probe = rclpy.create_node("vo_probe", context=ros_context)
    for n in (node, probe):
        executor.add_node(n)
    out: list[Odometry] = []
    probe.create_subscription(Odometry, topics.VISION_ODOMETRY, out.append, qos.STATE)
    images = probe.create_publisher(Image, topics.CAMERA_IMAGE, qos.SENSOR_DATA)
    infos = probe.create_publisher(CameraInfo, topics.CAMERA_INFO, qos.SENSOR_DATA)
    rotations = probe.create_publisher(QuaternionStamped, topics.ROTATION, qos.STATE)
    offsets = probe.create_publisher(Vector3Stamped, topics.CORRIDOR_OFFSET, qos.STATE)
    assert spin_until(lambda: offsets.get_subscription_count() > 0 and
                      images.get_subscription_count() > 0, 10.0)
    model = load_camera_model("")
    mount = CameraExtrinsics()
    without = {7, 8, 15}  # frames whose offsets the vision did not find
    for k, (t, image, r_ck, base) in enumerate(frames):
        stamp = s_to_stamp(t)
        infos.publish(model_to_camera_info(model, stamp, "camera_optical_frame"))
        if k == 20:  # a damaged image: counted, the pipeline carries on
            bad = Image(header=array_to_image(image, "bgr8", stamp, "c").header,
                        encoding="bgr8", height=240, width=320, step=960, data=b"\x00" * 10)
            images.publish(bad)
            assert spin_until(lambda: node.diagnostics.health.counters["bad input"] > 0, 5.0)
            continue
        images.publish(array_to_image(image, "bgr8", stamp, "camera_optical_frame"))
        rotations.publish(rotation_to_quaternion(r_ck, array_to_image(
            image[:1, :1], "bgr8", stamp, "c").header))
        if k not in without:
            camera = base + (r_ck.T @ mount.body_from_optical().T) @ np.array(mount.offset_m)
            offsets.publish(offset_to_vector3(camera[1] / CORRIDOR.half_width_m,
                                              camera[2] / CORRIDOR.half_height_m, stamp,
                                              "corridor"))
        expected = len([j for j in range(k + 1) if j != 20])
        spin_until(lambda e=expected: len(out) >= e - 1 or
                   node.diagnostics.health.counters["frames"] >= e, 5.0)
    assert spin_until(lambda: len(out) >= 27, 10.0), len(out)
    health = node.diagnostics.health.counters
    assert health["without offsets"] >= len(without) - 1 and health["bad input"] == 1
    ms = [msg_to_vision_odometry(m) for m in out]
    truth = {round(t, 3): base for t, _, _, base in frames}
    x0 = ms[0].travelled_m - truth[round(ms[0].stamp_s, 3)][0]
    for m in ms[1:]:
        base = truth[round(m.stamp_s, 3)]
        assert m.travelled_m - x0 == pytest.approx(base[0], abs=0.04)
        assert (m.y_m, m.z_m) == pytest.approx((base[1], base[2]), abs=0.04)
        yaw = Rotation.from_quat(m.orientation_xyzw).as_euler("ZYX")[0]
        assert yaw == pytest.approx(0.03, abs=1e-6)
    assert ms[0].travelled_var_m2 >= 1e4  # the first frame: the distance is not tied yet
    assert ms[-1].travelled_var_m2 - ms[1].travelled_var_m2 < 1.0  # one chain throughout
    stamps = [stamp_to_s(m.header.stamp) for m in out]
    assert stamps == sorted(stamps) and 20 not in [round((s - T0) * 10) for s in stamps]
