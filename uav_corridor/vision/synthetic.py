"""Synthetic corridor images with exact ground truth (seed 2.2), rendered with OpenCV.

A ray caster: every pixel's ray from the camera (inside a box corridor) hits the left wall,
the right wall, the floor, the ceiling or an end wall; the hit point's coordinates on that
face index a procedural texture (vision.decor: doors with frames, baseboards, notice boards,
floor tiles, ceiling panels and lights; or vision.clutter), sampled with `cv2.remap` from a
mip-map level matching the pixel's footprint. Rendering at 2x and downsizing with area
averaging anti-aliases the edges. Faces are shaded differently (and darken with distance), so
the corridor's corners are edges, as in a real corridor. Then optional blur, Gaussian noise
and JPEG compression.

The truth: R_c_from_k from the camera's attitude (ZYX Euler roll/pitch/yaw of its FLU body
in the corridor frame: positive roll banks right, positive pitch puts the nose down, positive
yaw turns left; the optical frame is the body's x right = -y, y down = -z, z forward = x),
y_r = y / (width / 2), z_r = z / (height / 2) and the finite VP (the corridor axis projected
with the ideal pinhole K). Everything is deterministic for given seeds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.vision.clutter import Clutter
from uav_corridor.vision.clutter_paint import clutter_textures
from uav_corridor.vision.decor import standard_textures

#: R_c_from_k of a camera looking along the corridor, level: optical x = -y_k, y = -z_k,
#: z = x_k (the columns are the corridor axes in the camera frame).
R_C_FROM_K_LEVEL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])

_MIP_LEVELS = 6
#: brightness of each face (left, right, floor, ceiling, end, entrance): lit from ceiling
#: lights, the walls are brighter than the ceiling; the two walls differ a little
_FACE_SHADE = np.array([1.0, 0.9, 0.85, 0.68, 0.8, 0.8])
_FACES = ("left", "right", "floor", "ceiling", "end", "entrance")


@dataclass(frozen=True)
class CorridorScene:
    """A box corridor from x = 0 (entrance) to x = length_m and what is on its faces."""

    width_m: float = 2.0
    height_m: float = 2.5
    length_m: float = 40.0
    door_spacing_m: tuple[float, float] = (3.0, 6.0)   # uniform range between doors
    door_width_m: float = 0.9
    door_height_m: float = 2.05
    baseboard_height_m: float = 0.08
    tile_m: float = 0.5
    ceiling_panel_m: float = 0.6
    light_spacing_m: float = 3.0
    texture_px_per_m: float = 100.0
    seed: int = 0
    clutter: Clutter | None = None   # vision.clutter: replaces the faces' standard decor

    def __post_init__(self) -> None:
        for key in ("width_m", "height_m", "length_m", "texture_px_per_m"):
            if not getattr(self, key) > 0:
                raise ValueError(f"scene {key} must be positive")


@dataclass(frozen=True)
class Noise:
    """Image degradations applied in this order: blur, Gaussian noise, JPEG."""

    blur_sigma_px: float = 0.0
    noise_sigma: float = 0.0      # gray levels (0-255)
    jpeg_quality: int = 0         # 0: no JPEG round trip

    def __post_init__(self) -> None:
        if self.blur_sigma_px < 0 or self.noise_sigma < 0 or not 0 <= self.jpeg_quality <= 100:
            raise ValueError(f"invalid noise {self}")


NOISE_LEVELS: dict[str, Noise] = {
    "none": Noise(),
    "low": Noise(0.5, 2.0, 90),
    "moderate": Noise(0.8, 5.0, 75),
    "high": Noise(1.2, 10.0, 50),
}


@dataclass(frozen=True, eq=False)
class SyntheticFrame:
    """A rendered image and its exact truth."""

    image: np.ndarray                 # HxWx3 BGR uint8
    camera: CameraModel
    rotation: np.ndarray              # R_c_from_k
    vanishing_point: tuple[float, float] | None  # px (ideal pinhole), None if not ahead
    lateral: float                    # y_r
    vertical: float                   # z_r
    y_m: float
    z_m: float
    scene: CorridorScene = field(repr=False)


def rotation_from_attitude(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """R_c_from_k of a camera with this attitude (see the module docstring)."""
    k_from_b = Rotation.from_euler("ZYX", [yaw_rad, pitch_rad, roll_rad]).as_matrix()
    return R_C_FROM_K_LEVEL @ k_from_b.T


def render_corridor(camera: CameraModel, *, y_m: float = 0.0, z_m: float = 0.0,
                    roll_rad: float = 0.0, pitch_rad: float = 0.0, yaw_rad: float = 0.0,
                    x_m: float = 0.5, scene: CorridorScene | None = None,
                    noise: Noise | str = "none", seed: int = 0,
                    supersample: int = 2) -> SyntheticFrame:
    """Render the corridor seen by `camera` at (x_m, y_m, z_m) in the corridor frame."""
    scene = scene or CorridorScene()
    if isinstance(noise, str):
        if noise not in NOISE_LEVELS:
            raise ValueError(f"unknown noise level {noise!r} (one of {list(NOISE_LEVELS)})")
        noise = NOISE_LEVELS[noise]
    half_w, half_h = scene.width_m / 2, scene.height_m / 2
    if not (abs(y_m) < half_w and abs(z_m) < half_h and 0 <= x_m < scene.length_m):
        raise ValueError(f"camera ({x_m}, {y_m}, {z_m}) m is outside the corridor")
    rotation = rotation_from_attitude(roll_rad, pitch_rad, yaw_rad)
    big = camera.scaled(camera.width * supersample, camera.height * supersample)
    image = _ray_cast(big, rotation, np.array([x_m, y_m, z_m]), scene)
    image = cv2.resize(image, (camera.width, camera.height), interpolation=cv2.INTER_AREA)
    if scene.clutter is not None and scene.clutter.vignette > 0:
        image = _vignette(image, scene.clutter.vignette)
    image = degrade(image, noise, seed)
    ahead = rotation[:, 0]
    vp = None
    if ahead[2] > 1e-9:
        vp = (float(camera.fx * ahead[0] / ahead[2] + camera.cx),
              float(camera.fy * ahead[1] / ahead[2] + camera.cy))
    return SyntheticFrame(image, camera, rotation, vp, y_m / half_w, z_m / half_h, y_m, z_m,
                          scene)


def degrade(image: np.ndarray, noise: Noise, seed: int) -> np.ndarray:
    """Blur, additive Gaussian noise and a JPEG round trip (seeded)."""
    out = image
    if noise.blur_sigma_px > 0:
        out = cv2.GaussianBlur(out, (0, 0), noise.blur_sigma_px)
    if noise.noise_sigma > 0:
        rng = np.random.default_rng(seed)
        noisy = out.astype(np.float32) + rng.normal(0.0, noise.noise_sigma, out.shape)
        out = np.clip(noisy + 0.5, 0, 255).astype(np.uint8)
    if noise.jpeg_quality > 0:
        ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, noise.jpeg_quality])
        if ok:
            out = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    return out


def _vignette(image: np.ndarray, amount: float) -> np.ndarray:
    h, w = image.shape[:2]
    v, u = np.ogrid[:h, :w]
    r2 = ((u - (w - 1) / 2) ** 2 + (v - (h - 1) / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
    gain = (1.0 - amount * r2).astype(np.float32)
    return np.clip(image * gain[:, :, None] + 0.5, 0, 255).astype(np.uint8)


# --- ray casting ----------------------------------------------------------------------------

def _pixel_rays(camera: CameraModel) -> np.ndarray:
    """(H*W, 2) normalised image coordinates of every pixel centre (lens model honoured)."""
    u, v = np.meshgrid(np.arange(camera.width, dtype=np.float64),
                       np.arange(camera.height, dtype=np.float64))
    pix = np.column_stack((u.ravel(), v.ravel()))
    if camera.has_distortion:
        pix = camera.undistort_pixels(pix)
    return camera.normalise(pix)


def _ray_cast(camera: CameraModel, rotation: np.ndarray, origin: np.ndarray,
              scene: CorridorScene) -> np.ndarray:
    xy = _pixel_rays(camera)
    rays = xy @ rotation[:2] + rotation[2]          # corridor-frame ray per pixel (R^T r_c)
    half_w, half_h = scene.width_m / 2, scene.height_m / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        t_y = np.where(rays[:, 1] > 0, (half_w - origin[1]) / rays[:, 1],
                       (-half_w - origin[1]) / rays[:, 1])
        t_z = np.where(rays[:, 2] > 0, (half_h - origin[2]) / rays[:, 2],
                       (-half_h - origin[2]) / rays[:, 2])
        t_x = np.where(rays[:, 0] > 0, (scene.length_m - origin[0]) / rays[:, 0],
                       -origin[0] / rays[:, 0])
    t_all = np.nan_to_num(np.column_stack((t_y, t_z, t_x)), nan=np.inf, posinf=np.inf)
    t_all[t_all <= 0] = np.inf
    which = np.argmin(t_all, axis=1)
    t = t_all[np.arange(len(rays)), which]
    hit = origin + rays * t[:, None]
    face = np.where(which == 0, np.where(rays[:, 1] > 0, 0, 1),
                    np.where(which == 1, np.where(rays[:, 2] < 0, 2, 3),
                             np.where(rays[:, 0] > 0, 4, 5)))
    clutter = scene.clutter
    panel_colour = np.zeros((0, 3))
    if clutter is not None and clutter.panels:   # door leaves swung into the corridor
        face, t, hit, panel_colour = _panels(clutter, origin, rays, face, t, hit, half_h)
    ppm = scene.texture_px_per_m
    # texture coordinates (columns s, rows r, in texture pixels) of every face
    along = hit[:, 0] * ppm
    across = (hit[:, 1] + half_w) * ppm
    up = (half_h - hit[:, 2]) * ppm                 # row 0 at the ceiling
    s = np.where(face < 4, along, across)
    r = np.where(face < 2, up, np.where(face < 4, across, up))
    if clutter is None:
        shade = _FACE_SHADE[face] / np.sqrt(1.0 + (t / 18.0) ** 2)
    else:
        face_shade = np.array([*clutter.face_shade, *([0.85] * len(panel_colour))])
        shade = face_shade[face] / np.sqrt(1.0 + (t / clutter.falloff_m) ** 2)
        if clutter.light_pool > 0:
            pool = np.cos(2 * math.pi * hit[:, 0] / clutter.light_period_m)
            shade *= np.where(face < 4, 1.0 + clutter.light_pool * (pool - 1) / 2, 1.0)
    h, w = camera.height, camera.width
    footprint = _footprint(s.reshape(h, w), r.reshape(h, w)).ravel()
    level = np.clip(np.floor(np.log2(np.maximum(footprint, 1.0))), 0, _MIP_LEVELS - 1)
    out = np.zeros((len(rays), 3), np.float32)
    textures = _textures(scene)
    for f in range(len(_FACES)):
        for lev in range(_MIP_LEVELS):
            sel = np.flatnonzero((face == f) & (level == lev))
            if len(sel) == 0:
                continue
            tex = textures[f][lev]
            scale = 0.5 ** lev
            out[sel] = _sample(tex, s[sel] * scale, r[sel] * scale)
    for k, colour in enumerate(panel_colour):
        out[face == 6 + k] = colour
    out *= shade[:, None]
    return np.clip(out + 0.5, 0, 255).astype(np.uint8).reshape(h, w, 3)


def _panels(clutter: Clutter, origin: np.ndarray, rays: np.ndarray, face: np.ndarray,
            t: np.ndarray, hit: np.ndarray, half_h: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Nearer hits on the vertical panels (door leaves): faces 6, 7, ... and their
    colours."""
    colours = []
    face, t, hit = face.copy(), t.copy(), hit.copy()
    for k, p in enumerate(clutter.panels):
        normal = np.array([-p.dy, p.dx])
        denom = rays[:, :2] @ normal
        with np.errstate(divide="ignore", invalid="ignore"):
            tp = ((np.array([p.x_m, p.y_m]) - origin[:2]) @ normal) / denom
        point = origin + rays * np.nan_to_num(tp, nan=0.0, posinf=0.0, neginf=0.0)[:, None]
        along = (point[:, 0] - p.x_m) * p.dx + (point[:, 1] - p.y_m) * p.dy
        z = point[:, 2] + half_h
        sel = (tp > 0) & (tp < t) & (along >= 0) & (along <= p.length_m) & \
            (z >= p.z0_m) & (z <= p.z1_m)
        face[sel], t[sel], hit[sel] = 6 + k, tp[sel], point[sel]
        colours.append(p.colour)
    return face, t, hit, np.array(colours, np.float32).reshape(-1, 3)


def _sample(tex: np.ndarray, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Bilinear texture samples at (cols, rows): cv2.remap on maps folded into a 2-D block
    (remap's maps must be narrower than 32767 in both directions)."""
    n = len(cols)
    width = 4096
    padded = -(-n // width) * width
    mx = np.zeros(padded, np.float32)
    my = np.zeros(padded, np.float32)
    mx[:n], my[:n] = cols, rows
    block = cv2.remap(tex, mx.reshape(-1, width), my.reshape(-1, width), cv2.INTER_LINEAR,
                      borderMode=cv2.BORDER_REFLECT)
    return block.reshape(-1, 3)[:n]


def _footprint(s: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Texture pixels covered by one image pixel (for the mip-map level)."""
    ds_u, ds_v = np.abs(np.diff(s, axis=1, append=s[:, -1:])), \
        np.abs(np.diff(s, axis=0, append=s[-1:]))
    dr_u, dr_v = np.abs(np.diff(r, axis=1, append=r[:, -1:])), \
        np.abs(np.diff(r, axis=0, append=r[-1:]))
    # a face boundary makes a jump: cap it so edges do not pick a blurry level
    fp = np.maximum(np.hypot(ds_u, dr_u), np.hypot(ds_v, dr_v))
    return np.minimum(fp, 2.0 ** (_MIP_LEVELS - 1))


# --- procedural textures (drawn in float, stored as a uint8 mip-map pyramid per face) -------

@lru_cache(maxsize=4)
def _textures(scene: CorridorScene) -> tuple[tuple[np.ndarray, ...], ...]:
    rng = np.random.default_rng(scene.seed)
    if scene.clutter is not None:
        faces = clutter_textures(scene, scene.clutter)
    else:
        faces = standard_textures(scene, rng)
    pyramids = []
    for tex in faces:
        levels = [np.clip(tex + 0.5, 0, 255).astype(np.uint8)]
        for _ in range(_MIP_LEVELS - 1):
            levels.append(cv2.pyrDown(levels[-1]))
        pyramids.append(tuple(levels))
    return tuple(pyramids)
