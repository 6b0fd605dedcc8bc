"""The corridor visual odometry: back-projection onto the corridor's planes, the frame queue,
the mounting, and the distance travelled on the simulator's rendered corridor."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.vision.corridor_planes import CEILING, FLOOR, LEFT_WALL, RIGHT_WALL, back_project
from uav_corridor.vision.frame_queue import FrameQueue
from uav_corridor.vision.mounting import (
    CameraExtrinsics,
    base_link_offsets,
    corridor_from_body,
    yaw_pitch_roll,
)
from uav_corridor.vision.odometry import (
    CorridorOdometry,
    FrameGeometry,
    OdometryError,
    OdometryFailure,
)

CORRIDOR = CorridorGeometry()
MOUNT = CameraExtrinsics()


def r_c_from_k(yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """Camera attitude in the corridor (base_link yawed/pitched/rolled, default mount)."""
    r_k_b = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
    return (r_k_b @ MOUNT.body_from_optical()).T


@pytest.mark.parametrize(("point", "plane"), [
    ((3.0, 1.0, 0.2), LEFT_WALL), ((2.0, -1.0, -0.7), RIGHT_WALL),
    ((4.0, 0.3, 1.25), CEILING), ((1.5, -0.4, -1.25), FLOOR)])
@pytest.mark.parametrize("attitude", [(0.0, 0.0, 0.0), (0.1, -0.05, 0.08)])
def test_a_ray_meets_the_plane_its_point_is_on(point: tuple[float, float, float], plane: int,
                                               attitude: tuple[float, float, float]) -> None:
    camera = np.array([0.0, 0.25, -0.1])  # corridor frame, camera at x = 0
    r = r_c_from_k(*attitude)
    ray = r @ (np.array(point) - camera)  # into the optical frame
    bp = back_project(ray / ray[2], r, camera[1], camera[2], 1.0, 1.25)
    assert bp.valid[0] and bp.plane[0] == plane
    assert np.allclose(bp.points_m[0], point, atol=1e-9)
    assert bp.along_m[0] == pytest.approx(point[0])


def test_rays_backwards_or_on_an_edge_are_not_used() -> None:
    r = r_c_from_k()
    behind = r @ np.array([-1.0, 0.2, 0.1])
    edge = r @ np.array([2.0, 1.0, 1.25])  # exactly the left wall / ceiling corner
    bp = back_project(np.vstack([behind, edge]), r, 0.0, 0.0, 1.0, 1.25, plane_margin=0.05)
    assert not bp.valid.any()


def test_mount_matches_the_simulators() -> None:
    from uav_corridor.sim.camera import CameraMount

    for tilt in (0.0, 0.2):
        ours = CameraExtrinsics((0.05, 0.0, 0.02), tilt).body_from_optical()
        assert np.allclose(ours, CameraMount((0.05, 0.0, 0.02), tilt).body_from_optical())


def test_body_attitude_and_offsets_come_back_through_the_mount() -> None:
    yaw, pitch, roll = 0.05, -0.03, 0.02
    r_k_b = corridor_from_body(r_c_from_k(yaw, pitch, roll), MOUNT)
    assert yaw_pitch_roll(r_k_b) == pytest.approx((yaw, pitch, roll), abs=1e-12)
    base = np.array([0.0, 0.3, -0.2])
    camera = base + r_k_b @ np.array(MOUNT.offset_m)
    assert base_link_offsets(camera[1], camera[2], r_k_b, MOUNT) == pytest.approx(
        (0.3, -0.2), abs=1e-12)


def test_frames_leave_the_queue_in_order_with_or_without_offsets() -> None:
    q = FrameQueue(wait_ns=300, max_pending=10)
    assert q.add("image", 100, "i1") == []
    assert q.add("rotation", 100, "r1") == []  # waits for its offsets
    assert [f.stamp for f in q.add("offset", 100, "o1")] == [100]
    q.add("image", 200, "i2")
    q.add("image", 250, "skipped by the vision")
    q.add("rotation", 200, "r2")  # its offsets fail
    q.add("image", 300, "i3")
    q.add("rotation", 300, "r3")
    out = q.add("offset", 300, "o3")  # a newer frame's offsets: frame 200 goes without
    assert [(f.stamp, f.offset) for f in out] == [(200, None), (300, "o3")]
    assert q.counts["dropped"] == 1 and q.counts["without offsets"] == 1
    q.add("image", 400, "i4")
    q.add("rotation", 400, "r4")
    q.add("image", 800, "i5")
    out = q.add("rotation", 800, "r5")  # 400 waited long enough (pose node failing)
    assert [f.stamp for f in out] == [400]
    assert q.add("offset", 350, "late") == [] and q.counts["late"] == 1


def test_bad_inputs_are_refused() -> None:
    from uav_corridor.common.camera_model import CameraModel

    vo = CorridorOdometry(CameraModel(200, 200, 159.5, 119.5, 320, 240), 2.0, 2.5)
    with pytest.raises(OdometryError, match="grey image"):
        vo.process(np.zeros((240, 320, 3), np.uint8), FrameGeometry(0.0, np.eye(3), 0, 0))
    with pytest.raises(OdometryError, match="does not match"):
        vo.process(np.zeros((100, 100), np.uint8), FrameGeometry(0.0, np.eye(3), 0, 0))
    with pytest.raises(OdometryError, match="finite"):
        vo.process(np.zeros((240, 320), np.uint8), FrameGeometry(0.0, np.eye(3), math.inf, 0))
    with pytest.raises(ValueError, match="positive"):
        CorridorOdometry(vo.camera, 0.0, 2.5)


@pytest.fixture(scope="module")
def rendered() -> list[tuple[float, float, np.ndarray, np.ndarray, tuple[float, float]]]:
    """(t, x, grey image, R_c_from_k, (y, z)) along x from 0.5 to 3.5 m at 0.4 m/s, 10 Hz,
    swaying and weaving, rendered by the simulator and JPEG-coded like its video link."""
    import cv2

    from uav_corridor.sim.camera import CameraMount, Renderer, load_camera_model
    from uav_corridor.sim.world import DecorConfig, RoomConfig, build_world_spec

    renderer = Renderer(build_world_spec(CORRIDOR, RoomConfig(), DecorConfig()),
                        load_camera_model(""))
    mount = CameraMount()
    frames = []
    try:
        for k, x in enumerate(np.arange(0.5, 3.5, 0.04)):
            t = k * 0.1
            yaw, pitch, roll = np.radians([2 * math.sin(0.7 * t), 2.5 * math.cos(1.3 * t),
                                           1.5 * math.sin(2 * t)])
            y, z = 0.3 - 0.1 * math.sin(0.5 * t), 0.1 * math.cos(0.4 * t)
            q = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()
            base = CORRIDOR.to_world(np.array([x, y, z]) - Rotation.from_quat(q).apply(
                mount.offset_m))
            image = renderer.render(mount, tuple(base), tuple(q))
            _ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 85])
            grey = cv2.cvtColor(cv2.imdecode(jpeg, cv2.IMREAD_COLOR), cv2.COLOR_BGR2GRAY)
            frames.append((t, float(x), grey, r_c_from_k(yaw, pitch, roll), (y, z)))
    finally:
        renderer.close()
    return frames


def _run(frames: list, noise_rad: float = 0.0, drop_offsets_every: int = 0,
         seed: int = 0) -> list:
    from uav_corridor.sim.camera import load_camera_model

    rng = np.random.default_rng(seed)
    vo = CorridorOdometry(load_camera_model(""), CORRIDOR.width_m, CORRIDOR.height_m)
    out = []
    for k, (t, x, grey, r, (y, z)) in enumerate(frames):
        noisy = Rotation.from_rotvec(rng.normal(0, noise_rad, 3)).as_matrix() @ r
        missing = drop_offsets_every and k % drop_offsets_every == drop_offsets_every - 1
        g = FrameGeometry(t, noisy, math.nan if missing else y, math.nan if missing else z)
        out.append((x, vo.process(grey, g)))
    return out


@pytest.mark.parametrize(("noise_rad", "drop"), [(0.0, 0), (0.002, 0), (0.002, 3)])
def test_the_distance_travelled_follows_the_truth(rendered: list, noise_rad: float,
                                                  drop: int) -> None:
    """3 m with true (or 0.11 deg noisy) vision geometry, every third frame without the
    offsets: the odometry's distance stays within 4 cm of the truth (keyframe changes
    freeze errors of a few mm to 2 cm: the renderer does not smooth edges), and its own
    lateral and vertical position within 2 cm RMS of the camera's."""
    steps = _run(rendered, noise_rad, drop)
    x0 = steps[0][0]
    assert steps[0][1].reason is OdometryFailure.FIRST_FRAME
    ok = [(x, s) for x, s in steps[1:] if s.ok]
    assert len(ok) >= 0.9 * (len(steps) - 1)
    errors = [s.travelled_m - (x - x0) for x, s in ok]
    assert max(abs(e) for e in errors) < 0.04, errors
    assert sum(s.new_keyframe for _, s in ok) >= 2  # it did chain keyframes
    own = np.array([(s.camera_y_m - f[4][0], s.camera_z_m - f[4][1])
                    for (_, s), f in zip(steps[1:], rendered[1:], strict=True) if s.ok])
    assert np.all(np.sqrt(np.mean(own ** 2, axis=0)) < 0.02) and np.all(np.abs(own) < 0.05)


def test_a_gap_or_a_blank_frame_restarts_the_chain(rendered: list) -> None:
    from uav_corridor.sim.camera import load_camera_model

    vo = CorridorOdometry(load_camera_model(""), CORRIDOR.width_m, CORRIDOR.height_m)
    t, _, grey, r, (y, z) = rendered[0]
    vo.process(grey, FrameGeometry(t, r, y, z))
    blank = vo.process(np.zeros_like(grey), FrameGeometry(t + 0.1, r, y, z))
    assert not blank.ok and blank.reason in (OdometryFailure.TOO_FEW_TRACKS,
                                             OdometryFailure.NO_POSE)
    late = vo.process(grey, FrameGeometry(t + 5.0, r, y, z))
    assert late.reason is OdometryFailure.GAP
    unknown = CorridorOdometry(vo.camera, 2.0, 2.5).process(
        grey, FrameGeometry(t, r, math.nan, math.nan))
    assert unknown.reason is OdometryFailure.NO_OFFSETS
