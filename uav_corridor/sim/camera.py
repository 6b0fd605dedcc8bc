"""The onboard camera: pinhole model -> PyBullet matrices, the renderer, and the video link.

Frames: the camera optical frame (x right, y down, z forward) sits in base_link (FLU) at
`offset_m`, looking along the body's x axis and pitched down by `tilt_rad`. The OpenGL
projection is built from K exactly, so that a world point the camera model projects to
pixel (u, v) (0-based, pixel centres at integers) is rendered at that pixel:
    x_ndc = 2 fx/W X/Z + 2 (cx + 0.5)/W - 1,   y_ndc = 1 - 2 (fy Y/Z + cy + 0.5)/H.
Rendering (PyBullet's CPU ER_TINY_RENDERER, ~30 ms a frame) runs in a worker process with
its own PyBullet client holding the same static world, so it never shares a core with the
physics; the worker also serves each frame on the MJPEG-over-HTTP video link
(`uav_corridor.camera.mjpeg.MjpegServer`), which `cv2.VideoCapture(url)` opens like an IP
camera.
"""

from __future__ import annotations

import collections
import contextlib
import socket
import subprocess
import sys
from dataclasses import dataclass
from multiprocessing.connection import Connection

import numpy as np

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.sim.config import CameraConfig
from uav_corridor.sim.fastmath import Quat, Vec3
from uav_corridor.sim.world import WorldSpec, create_bodies
from uav_corridor.util.paths import config_file

#: base_link <- optical frame at zero tilt: optical x = -body y, y = -body z, z = body x
BODY_FROM_OPTICAL_LEVEL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
#: OpenGL camera frame (x right, y up, z backwards) <- optical frame
GL_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0])
STARTUP_TIMEOUT_S = 60.0
#: light mostly from above, mostly ambient: ceiling ~ 0.8 of its colour, walls 0.8, floor
#: ~1.1 (world.py picks the colours so that floor, walls and ceiling differ in luminance)
LIGHT = {"lightDirection": (0.3, 0.0, 1.0), "lightColor": (1.0, 1.0, 1.0),
         "lightAmbientCoeff": 0.8, "lightDiffuseCoeff": 0.3, "lightSpecularCoeff": 0.0,
         "shadow": 0}


class CameraError(RuntimeError):
    """The camera model cannot be loaded or the renderer process failed."""


@dataclass(frozen=True)
class CameraMount:
    """Where the camera sits on base_link (FLU)."""

    offset_m: Vec3 = (0.05, 0.0, 0.0)
    tilt_rad: float = 0.0

    def body_from_optical(self) -> np.ndarray:
        c, s = np.cos(self.tilt_rad), np.sin(self.tilt_rad)
        pitch_down = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        return pitch_down @ BODY_FROM_OPTICAL_LEVEL

    def world_from_optical(self, position_m: Vec3, orientation_xyzw: Quat
                           ) -> tuple[np.ndarray, np.ndarray]:
        """(R, t): optical-frame points p map to world points R p + t."""
        from scipy.spatial.transform import Rotation

        r_wb = Rotation.from_quat(orientation_xyzw).as_matrix()
        t = np.asarray(position_m, float) + r_wb @ np.asarray(self.offset_m, float)
        return r_wb @ self.body_from_optical(), t


def projection_matrix(model: CameraModel, near_m: float, far_m: float) -> tuple[float, ...]:
    """OpenGL projection (column-major 16 values, as PyBullet takes it) from K exactly."""
    w, h = model.width, model.height
    proj = np.array([
        [2 * model.fx / w, 0.0, 1 - 2 * (model.cx + 0.5) / w, 0.0],
        [0.0, 2 * model.fy / h, 2 * (model.cy + 0.5) / h - 1, 0.0],
        [0.0, 0.0, -(far_m + near_m) / (far_m - near_m), -2 * far_m * near_m / (far_m - near_m)],
        [0.0, 0.0, -1.0, 0.0]])
    return tuple(float(v) for v in proj.T.ravel())


def view_matrix(world_from_optical: np.ndarray, centre_m: np.ndarray) -> tuple[float, ...]:
    """OpenGL view matrix (column-major) of a camera at `centre_m` with that orientation."""
    gl_from_world = GL_FROM_OPTICAL @ world_from_optical.T
    view = np.eye(4)
    view[:3, :3] = gl_from_world
    view[:3, 3] = -gl_from_world @ centre_m
    return tuple(float(v) for v in view.T.ravel())


def load_camera_model(camera_info_url: str, hfov_rad: float = 0.0) -> CameraModel:
    """The camera's intrinsics (config/camera.yaml by default), distortion-free.

    The renderer draws an ideal pinhole image, so the distortion coefficients are dropped;
    `hfov_rad` > 0 replaces K by an ideal camera of that field of view and the same size.
    """
    from uav_corridor.common.camera_model import CameraInfoError

    try:
        model = CameraModel.load(camera_info_url or config_file("camera.yaml"))
    except CameraInfoError as exc:
        raise CameraError(str(exc)) from None
    if hfov_rad > 0:
        return CameraModel.from_fov(model.width, model.height, hfov_rad)
    return CameraModel(model.fx, model.fy, model.cx, model.cy, model.width, model.height,
                       (), "plumb_bob", model.name)


class Renderer:
    """Renders the static world from a camera pose in its own PyBullet DIRECT client."""

    def __init__(self, world: WorldSpec, model: CameraModel, near_m: float = 0.02,
                 far_m: float = 50.0) -> None:
        from uav_corridor.sim.physics import import_pybullet

        p = self._p = import_pybullet()
        self.model = model
        self.client = p.connect(p.DIRECT)
        create_bodies(p, self.client, world, physics=False)
        self._proj = projection_matrix(model, near_m, far_m)

    def render_view(self, view: tuple[float, ...]) -> np.ndarray:
        """A BGR uint8 image (H x W x 3) for a column-major view matrix."""
        p = self._p
        w, h = self.model.width, self.model.height
        _, _, rgba, _, _ = p.getCameraImage(
            w, h, viewMatrix=view, projectionMatrix=self._proj, renderer=p.ER_TINY_RENDERER,
            flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=self.client, **LIGHT)
        rgba = np.asarray(rgba, np.uint8).reshape(h, w, 4)
        return np.ascontiguousarray(rgba[:, :, 2::-1])

    def render(self, mount: CameraMount, position_m: Vec3, orientation_xyzw: Quat
               ) -> np.ndarray:
        r, t = mount.world_from_optical(position_m, orientation_xyzw)
        return self.render_view(view_matrix(r, t))

    def close(self) -> None:
        self._p.disconnect(physicsClientId=self.client)


@dataclass(frozen=True)
class CameraFrame:
    """A rendered frame: capture stamp (simulated), render time, image if it was asked for."""

    seq: int
    stamp_s: float
    render_s: float
    image: np.ndarray | None


@dataclass(frozen=True)
class RendererSettings:
    near_m: float
    far_m: float
    video_host: str
    video_port: int
    jpeg_quality: int


class CameraLink:
    """The renderer worker process and its video link, driven from the simulation loop.

    `request` asks for a frame at a pose and returns at once; `poll` hands back a finished
    frame. While a frame is being rendered, further requests are skipped (counted), unless
    `lockstep` is set: then `request` first waits for the previous frame, so every frame is
    rendered (and the simulation runs no faster than the renderer).
    """

    def __init__(self, config: CameraConfig, world: WorldSpec,
                 return_images: bool | None = None) -> None:
        self.model = load_camera_model(config.camera_info_url, config.hfov_rad)
        self.mount = CameraMount(tuple(config.offset_m), config.tilt_rad)  # type: ignore[arg-type]
        self.lockstep = bool(config.lockstep)
        self.return_images = bool(config.publish_images if return_images is None
                                  else return_images)
        self.counters: collections.Counter = collections.Counter(
            {"requested": 0, "rendered": 0, "skipped": 0})
        self.render_times_s: collections.deque[float] = collections.deque(maxlen=1000)
        settings = RendererSettings(config.near_m, config.far_m, config.video_host,
                                    config.video_port, config.jpeg_quality)
        # a fresh interpreter, not multiprocessing: no fork of a process that runs DDS
        # threads, and no re-import of whatever script started us
        ours, theirs = socket.socketpair()
        self._process = subprocess.Popen(
            [sys.executable, "-m", "uav_corridor.sim.renderer", str(theirs.fileno())],
            pass_fds=(theirs.fileno(),), stdout=subprocess.DEVNULL)
        theirs.close()
        self._conn = Connection(ours.detach())
        self._conn.send((world, self.model, settings))
        self._busy = False
        self._ready: CameraFrame | None = None
        self._seq = 0
        if not self._conn.poll(STARTUP_TIMEOUT_S):
            self.close()
            raise CameraError("the renderer process did not start")
        kind, detail = self._conn.recv()
        if kind != "ready":
            self.close()
            raise CameraError(f"the renderer process failed: {detail}")
        self.url: str = detail

    def request(self, stamp_s: float, position_m: Vec3, orientation_xyzw: Quat) -> bool:
        """Ask for a frame of the camera at this vehicle pose; False if skipped."""
        self.counters["requested"] += 1
        if self._busy:
            if not self.lockstep:
                self.counters["skipped"] += 1
                return False
            self._receive(block=True)
        r, t = self.mount.world_from_optical(position_m, orientation_xyzw)
        self._seq += 1
        self._conn.send(("render", self._seq, stamp_s, view_matrix(r, t), self.return_images))
        self._busy = True
        return True

    def _receive(self, block: bool) -> None:
        if not self._busy or not (block or self._conn.poll()):
            return
        try:
            _, seq, stamp_s, render_s, image = self._conn.recv()
        except (EOFError, OSError) as exc:
            raise CameraError("the renderer process died") from exc
        self._busy = False
        self.counters["rendered"] += 1
        self.render_times_s.append(render_s)
        self._ready = CameraFrame(seq, stamp_s, render_s, image)

    def poll(self) -> CameraFrame | None:
        """A finished frame, once (None when there is none)."""
        if self._busy:
            self._receive(block=False)
        frame, self._ready = self._ready, None
        return frame

    def wait(self, timeout_s: float = 10.0) -> CameraFrame | None:
        """Block until the frame being rendered is done (tests, benchmarks)."""
        if self._busy and self._conn.poll(timeout_s):
            self._receive(block=True)
        return self.poll()

    def close(self) -> None:
        if self._process.poll() is None:
            with contextlib.suppress(OSError, ValueError):
                self._conn.send(("stop",))
            try:
                self._process.wait(5.0)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
        self._conn.close()
