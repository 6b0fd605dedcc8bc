"""Message <-> core conversions: images, camera info, poses, odometry, commands."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image, Joy

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.common.measurements import PoseMeasurement, StateEstimate
from uav_corridor.ros.conversions import command, errors, image, odometry, path, pose, stamps


@pytest.mark.parametrize("t_s", [0.0, 1.5, 1797208228.402972114, 12.999999999])
def test_stamp_round_trip(t_s: float) -> None:
    stamp = stamps.s_to_stamp(t_s)
    assert 0 <= stamp.nanosec < 10**9
    assert stamps.stamp_to_s(stamp) == pytest.approx(t_s, abs=1e-9)


@pytest.mark.parametrize("encoding, shape, dtype", [
    ("bgr8", (4, 5, 3), np.uint8), ("mono8", (4, 5), np.uint8), ("rgba8", (2, 3, 4), np.uint8),
    ("mono16", (3, 2), np.uint16)])
def test_image_round_trip(encoding: str, shape: tuple[int, ...], dtype: type) -> None:
    arr = np.arange(np.prod(shape), dtype=dtype).reshape(shape)
    msg = image.array_to_image(arr, encoding, stamps.s_to_stamp(1.0), "cam")
    assert (msg.height, msg.width, msg.header.frame_id) == (shape[0], shape[1], "cam")
    np.testing.assert_array_equal(image.image_to_array(msg), arr)


def test_image_with_row_padding_and_big_endian_16_bit() -> None:
    msg = Image(height=2, width=2, encoding="mono16", is_bigendian=1, step=6)
    rows = [np.array([1, 513], ">u2").tobytes() + b"\0\0", np.array([2, 3], ">u2").tobytes()
            + b"\0\0"]
    msg.data = b"".join(rows)
    np.testing.assert_array_equal(image.image_to_array(msg), [[1, 513], [2, 3]])


@pytest.mark.parametrize("kwargs, match", [
    (dict(encoding="yuv422", height=2, width=2, step=4, data=bytes(8)), "unsupported"),
    (dict(encoding="mono8", height=0, width=0, step=0, data=b""), "zero-size"),
    (dict(encoding="bgr8", height=2, width=2, step=6, data=bytes(10)), "expected step"),
    (dict(encoding="bgr8", height=2, width=2, step=4, data=bytes(8)), "step 4 <"),
])
def test_bad_images_raise_conversion_errors(kwargs: dict, match: str) -> None:
    with pytest.raises(errors.MessageConversionError, match=match):
        image.image_to_array(Image(**kwargs))


def test_camera_info_round_trip_and_rejects_uncalibrated() -> None:
    model = CameraModel(200.0, 201.0, 159.5, 119.5, 320, 240, (0.1, -0.01, 0.0, 0.0, 0.0))
    msg = image.model_to_camera_info(model, stamps.s_to_stamp(0.0), "cam")
    assert image.camera_info_to_model(msg) == model
    with pytest.raises(errors.MessageConversionError, match="all zero"):
        image.camera_info_to_model(CameraInfo(width=320, height=240))


def test_pose_round_trip_and_validation() -> None:
    q = Rotation.from_euler("ZYX", [0.3, 0.1, -0.2]).as_quat()
    m = PoseMeasurement(3.25, np.array([1.0, 2.0, 3.0]), q)
    back = pose.pose_to_measurement(pose.measurement_to_pose(m, "world"))
    assert back.stamp_s == pytest.approx(3.25)
    np.testing.assert_allclose(back.position_m, m.position_m)
    np.testing.assert_allclose(back.orientation_xyzw, q)
    bad = PoseStamped()
    bad.pose.orientation.w = 2.0
    with pytest.raises(errors.MessageConversionError, match="norm"):
        pose.pose_to_measurement(bad)
    bad.pose.orientation.w = 1.0
    bad.pose.position.x = math.nan
    with pytest.raises(errors.MessageConversionError, match="non-finite"):
        pose.pose_to_measurement(bad)


def test_odometry_twist_is_in_the_child_frame_and_comes_back_in_the_world() -> None:
    yaw_left = Rotation.from_euler("z", 90, degrees=True).as_quat()
    est = StateEstimate(1.0, np.array([1.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), yaw_left,
                        np.eye(3) * 1e-4, np.diag([1e-2, 2e-2, 3e-2]))
    msg = odometry.estimate_to_odometry(est, "world", "base_link")
    # flying along world +x while facing world +y: the body sees the motion to its right
    assert (msg.twist.twist.linear.x, msg.twist.twist.linear.y) == pytest.approx((0.0, -1.0))
    assert msg.child_frame_id == "base_link"
    back = odometry.odometry_to_estimate(msg)
    np.testing.assert_allclose(back.velocity_m_s, est.velocity_m_s, atol=1e-12)
    np.testing.assert_allclose(back.velocity_cov, est.velocity_cov, atol=1e-12)


def test_command_round_trip_and_validation() -> None:
    cmd = AttitudeThrustCommand(2.5, 0.1, -0.05, 0.2, 0.55, True)
    back = command.joy_to_command(command.command_to_joy(cmd))
    assert back.armed and back.stamp_s == pytest.approx(2.5)
    assert (back.roll_rad, back.pitch_rad, back.yaw_rate_rad_s, back.thrust) == pytest.approx(
        (0.1, -0.05, 0.2, 0.55))
    with pytest.raises(errors.MessageConversionError, match="4 axes"):
        command.joy_to_command(Joy(axes=[0.0], buttons=[1]))
    with pytest.raises(errors.MessageConversionError, match="non-finite"):
        command.joy_to_command(Joy(axes=[0.0, math.inf, 0.0, 0.5], buttons=[0]))


def test_path_round_trip_and_rejects_empty_or_non_finite() -> None:
    points = [(0.5, 0.0, 1.2), (3.0, -0.1, 1.25), (6.0, 0.05, 1.3)]
    msg = path.waypoints_to_path(points, 12.5)
    assert msg.header.frame_id == "world" and stamps.stamp_to_s(msg.header.stamp) == 12.5
    assert all(p.pose.orientation.w == 1.0 for p in msg.poses)
    assert path.path_to_waypoints(msg) == points
    with pytest.raises(errors.MessageConversionError, match="no poses"):
        path.path_to_waypoints(path.waypoints_to_path([], 0.0))
    with pytest.raises(errors.MessageConversionError, match="path pose 1"):
        path.path_to_waypoints(path.waypoints_to_path([(0, 0, 1), (math.nan, 0, 1)], 0.0))


def test_odometry_decoder_matches_scipy_rotations() -> None:
    """The written-out quaternion algebra of the decoder against scipy's Rotation."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(3)
    for _ in range(50):
        quat = Rotation.random(random_state=rng).as_quat()
        velocity_cov = np.diag(rng.uniform(0.1, 1.0, 3))
        est = StateEstimate(2.5, rng.normal(size=3), rng.normal(size=3), quat, np.eye(3),
                            velocity_cov)
        msg = odometry.estimate_to_odometry(est, "world", "base_link")
        body_velocity = Rotation.from_quat(quat).inv().apply(est.velocity_m_s)
        t = msg.twist.twist.linear
        assert np.allclose((t.x, t.y, t.z), body_velocity)
        back = odometry.odometry_to_estimate(msg)
        assert back.stamp_s == est.stamp_s
        assert np.allclose(back.position_m, est.position_m)
        assert np.allclose(back.velocity_m_s, est.velocity_m_s)
        assert np.allclose(back.velocity_cov, velocity_cov)
        assert np.allclose(back.orientation_xyzw, quat)
