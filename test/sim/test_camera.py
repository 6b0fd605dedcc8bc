"""The onboard camera: PyBullet matrices reproduce the pinhole model, the rendered corridor's
edges sit where the model projects them, and the MJPEG video link opens in OpenCV."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.sim.camera import (
    CameraError,
    CameraLink,
    CameraMount,
    Renderer,
    load_camera_model,
    projection_matrix,
    view_matrix,
)
from uav_corridor.sim.config import CameraConfig
from uav_corridor.sim.world import DecorConfig, RoomConfig, build_world_spec

CORRIDOR = CorridorGeometry()
PLAIN = DecorConfig(tile_size_m=0, door_spacing_m=0, light_spacing_m=0, baseboard_height_m=0)
POSES = [((5.0, 0.3, 1.0), (0.1, 0.05, -0.03), 0.0), ((6.0, 0.0, 1.25), (0.0, 0.0, 0.0), 0.0),
         ((2.0, -0.4, 0.8), (-0.2, -0.1, 0.1), 0.0), ((6.0, 0.2, 1.4), (0.05, 0.0, 0.0), 0.3)]


def quat(ypr: tuple[float, float, float]) -> tuple[float, ...]:
    return tuple(Rotation.from_euler("ZYX", ypr).as_quat())


@pytest.mark.parametrize("model", [
    CameraModel(200.0, 200.0, 159.5, 119.5, 320, 240),
    CameraModel(410.0, 395.0, 300.2, 250.7, 640, 480),
    CameraModel.from_fov(160, 120, 1.2),
])
def test_gl_matrices_project_exactly_like_the_camera_model(model: CameraModel) -> None:
    mount = CameraMount((0.1, -0.02, 0.03), 0.2)
    r, t = mount.world_from_optical((1.0, 2.0, 1.5), quat((0.4, -0.1, 0.2)))
    proj = np.reshape(projection_matrix(model, 0.02, 50.0), (4, 4)).T  # column-major
    view = np.reshape(view_matrix(r, t), (4, 4)).T
    rng = np.random.default_rng(0)
    optical = np.column_stack([rng.uniform(-2, 2, 200), rng.uniform(-1.5, 1.5, 200),
                               rng.uniform(0.5, 20, 200)])
    world = optical @ r.T + t
    clip = (proj @ view @ np.column_stack([world, np.ones(len(world))]).T).T
    ndc = clip[:, :3] / clip[:, 3:]
    # NDC x = -1 is the left edge of pixel column 0, y = +1 the top of row 0
    u = (ndc[:, 0] + 1) / 2 * model.width - 0.5
    v = (1 - ndc[:, 1]) / 2 * model.height - 0.5
    assert np.allclose(np.column_stack([u, v]), model.project(optical), atol=1e-8)
    assert np.all((ndc[:, 2] > -1) & (ndc[:, 2] < 1))


def test_mount_looks_along_the_body_x_axis_and_tilts_down() -> None:
    level = CameraMount((0.05, 0.0, 0.0), 0.0).body_from_optical()
    assert np.allclose(level @ [0, 0, 1], [1, 0, 0])  # optical z = forward
    assert np.allclose(level @ [1, 0, 0], [0, -1, 0])  # optical x = right
    assert np.allclose(level @ [0, 1, 0], [0, 0, -1])  # optical y = down
    down = CameraMount((0.05, 0.0, 0.0), 0.3).body_from_optical() @ [0, 0, 1]
    assert down[2] == pytest.approx(-np.sin(0.3)) and down[0] == pytest.approx(np.cos(0.3))
    r, t = CameraMount((0.05, 0.0, 0.02), 0.0).world_from_optical((1.0, 0.0, 1.0),
                                                                  quat((np.pi / 2, 0, 0)))
    assert np.allclose(t, [1.0, 0.05, 1.02]) and np.allclose(r @ [0, 0, 1], [0, 1, 0])


def edge_offsets(image: np.ndarray, model: CameraModel, mount: CameraMount, pose: tuple,
                 edges: tuple[tuple[float, float], ...]) -> np.ndarray:
    """Signed distance (px) from each projected corridor edge point to the strongest
    luminance step across the edge in the rendered image."""
    grey = image.astype(np.float32).mean(axis=2)
    position, ypr, _ = pose
    r, t = mount.world_from_optical(position, quat(ypr))
    out = []
    for y, z in edges:
        xs = np.linspace(0.3, CORRIDOR.length_m - 0.5, 200)
        world = CORRIDOR.to_world(np.column_stack([xs, np.full_like(xs, y),
                                                   np.full_like(xs, z)]))
        optical = (world - t) @ r
        uv = model.project(optical[optical[:, 2] > 0.2])
        direction = (uv[-1] - uv[0]) / np.linalg.norm(uv[-1] - uv[0])
        normal = np.array([-direction[1], direction[0]])
        steps = np.arange(-6.0, 6.01, 0.25)
        for point in uv[::5]:
            if not (8 <= point[0] < model.width - 8 and 8 <= point[1] < model.height - 8):
                continue
            samples = (point + steps[:, None] * normal).astype(np.float32)
            profile = cv2.remap(grey, samples[None, :, 0], samples[None, :, 1],
                                cv2.INTER_LINEAR)[0]
            jumps = np.abs(np.diff(profile))
            assert np.ptp(profile) > 25, "the edge has no contrast"
            out.append(steps[np.argmax(jumps)] + 0.125)
    return np.array(out)


ALL_EDGES = tuple((s * CORRIDOR.half_width_m, h * CORRIDOR.half_height_m)
                  for s in (1, -1) for h in (1, -1))


@pytest.fixture(scope="module")
def plain_renderer() -> Renderer:
    renderer = Renderer(build_world_spec(CORRIDOR, RoomConfig(), PLAIN), load_camera_model(""))
    yield renderer
    renderer.close()


@pytest.mark.parametrize("pose", POSES)
def test_rendered_edges_sit_where_the_model_projects_them(plain_renderer: Renderer,
                                                          pose: tuple) -> None:
    mount = CameraMount((0.05, 0.0, 0.0), pose[2])
    image = plain_renderer.render(mount, pose[0], quat(pose[1]))
    assert image.shape == (240, 320, 3) and image.dtype == np.uint8
    offsets = edge_offsets(image, plain_renderer.model, mount, pose, ALL_EDGES)
    assert len(offsets) > 40
    assert np.median(np.abs(offsets)) <= 0.75
    assert np.percentile(np.abs(offsets), 90) <= 1.5
    assert abs(np.median(offsets)) <= 0.5  # no systematic shift (e.g. half a pixel)


def test_decorated_corridor_keeps_its_ceiling_edges_in_place() -> None:
    renderer = Renderer(build_world_spec(CORRIDOR, RoomConfig(), DecorConfig()),
                        load_camera_model(""))
    try:
        pose = POSES[0]
        mount = CameraMount((0.05, 0.0, 0.0), 0.0)
        image = renderer.render(mount, pose[0], quat(pose[1]))
        ceiling = ((CORRIDOR.half_width_m, CORRIDOR.half_height_m),
                   (-CORRIDOR.half_width_m, CORRIDOR.half_height_m))
        offsets = edge_offsets(image, renderer.model, mount, pose, ceiling)
        assert np.median(np.abs(offsets)) <= 0.75
        assert len(np.unique(image.reshape(-1, 3), axis=0)) > 8  # tiles, doors, lights
    finally:
        renderer.close()


def test_camera_model_comes_from_camera_info_or_a_field_of_view(tmp_path: Path) -> None:
    model = load_camera_model("")
    assert (model.fx, model.cx, model.width, model.height) == (200.0, 159.5, 320, 240)
    wide = load_camera_model("", hfov_rad=1.5)
    assert wide.width == 320 and wide.fx == pytest.approx(160 / np.tan(0.75))
    distorted = CameraModel(150.0, 150.0, 80.0, 60.0, 160, 120, (0.1, -0.02, 0, 0, 0))
    distorted.save(tmp_path / "cam.yaml")
    loaded = load_camera_model(f"file://{tmp_path / 'cam.yaml'}")
    assert loaded.width == 160 and not loaded.has_distortion  # rendered images are ideal
    with pytest.raises(CameraError, match="cannot read camera_info"):
        load_camera_model(str(tmp_path / "missing.yaml"))


def test_video_link_serves_frames_of_the_configured_size(tmp_path: Path,
                                                         tcp_port: int) -> None:
    CameraModel.from_fov(160, 120, 1.3).save(tmp_path / "small.yaml")
    config = replace(CameraConfig(), camera_info_url=str(tmp_path / "small.yaml"),
                     video_port=tcp_port, lockstep=True)
    link = CameraLink(config, build_world_spec(CORRIDOR, RoomConfig(), DecorConfig()),
                      return_images=True)
    try:
        assert link.url == f"http://127.0.0.1:{tcp_port}/stream.mjpg"
        pose = ((6.0, 0.0, 1.25), quat((0.0, 0.0, 0.0)))
        assert link.request(0.0, *pose)
        assert link.request(0.033, *pose)  # lockstep: waits for the first instead of skipping
        first = link.poll()
        assert first is not None and first.stamp_s == 0.0 and first.image.shape == (120, 160, 3)
        capture = cv2.VideoCapture(link.url)
        try:
            frames = []
            for k in range(40):
                link.request(0.066 + k / 30, *pose)
                if link.wait(5.0) is None:
                    continue
                ok, frame = capture.read() if capture.isOpened() else (False, None)
                if ok:
                    frames.append(frame)
                if len(frames) >= 2:
                    break
            assert frames and frames[-1].shape == (120, 160, 3)
            rendered = link.wait(0.1)
            assert rendered is None or rendered.image.shape == (120, 160, 3)
            assert np.abs(frames[-1].astype(int) - first.image.astype(int)).mean() < 8  # JPEG
        finally:
            capture.release()
        assert link.counters["skipped"] == 0 and link.render_times_s
    finally:
        link.close()


def test_without_lockstep_busy_frames_are_skipped(tcp_port: int) -> None:
    config = replace(CameraConfig(), video_port=tcp_port)
    link = CameraLink(config, build_world_spec(CORRIDOR, RoomConfig(), DecorConfig()))
    try:
        pose = ((6.0, 0.0, 1.25), (0.0, 0.0, 0.0, 1.0))
        assert link.request(0.0, *pose)
        assert not link.request(0.001, *pose)  # still rendering the first one
        assert link.counters["skipped"] == 1
        frame = link.wait(10.0)
        assert frame is not None and frame.image is None  # images stay in the worker
    finally:
        link.close()


def test_renderer_start_failure_is_reported(tcp_port: int) -> None:
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", tcp_port))
        taken.listen()
        config = replace(CameraConfig(), video_port=tcp_port)
        with pytest.raises(CameraError, match=f"cannot listen on 127.0.0.1:{tcp_port}"):
            CameraLink(config, build_world_spec(CORRIDOR, RoomConfig(), DecorConfig()))
