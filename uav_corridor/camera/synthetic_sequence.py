"""A directory of synthetic corridor frames with their truth, for camera_node to play.

`write_sequence` renders validation cases (`vision.validation.Case`: offsets, attitude, noise,
seed) with `vision.synthetic.render_corridor` to lossless PNG files
(`frame_0000.png`, ...) plus `truth.json`; the tests and `uav-corridor bench graph` feed the
directory to camera_node and compare what the graph publishes with the truth. Each frame's
image digest identifies it downstream (PNG is lossless, so the published bgr8 bytes equal the
rendered ones).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.vision.synthetic import CorridorScene, render_corridor
from uav_corridor.vision.validation import Case

TRUTH_FILE = "truth.json"


@dataclass(frozen=True, eq=False)
class SequenceFrame:
    """One written frame and its truth (R_c_from_k, y_r, z_r, metric y, z, VP in pixels)."""

    path: Path
    digest: str
    rotation: np.ndarray
    lateral: float
    vertical: float
    y_m: float
    z_m: float
    vanishing_point: tuple[float, float] | None


def image_digest(image: np.ndarray) -> str:
    """Content digest of an image array (shape and bytes)."""
    arr = np.ascontiguousarray(image)
    return hashlib.blake2b(repr(arr.shape).encode() + arr.tobytes(), digest_size=16).hexdigest()


def write_sequence(directory: str | Path, camera: CameraModel, cases: list[Case],
                   scene: CorridorScene | None = None) -> list[SequenceFrame]:
    """Render the validation cases (offsets, attitude, noise, seed) as PNG files plus
    truth.json; returns the frames."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    scene = scene or CorridorScene()
    frames, records = [], []
    for i, case in enumerate(cases):
        truth = render_corridor(camera, y_m=case.y_r * scene.width_m / 2,
                                z_m=case.z_r * scene.height_m / 2, roll_rad=case.roll_rad,
                                pitch_rad=case.pitch_rad, yaw_rad=case.yaw_rad, scene=scene,
                                noise=case.noise, seed=case.seed)
        path = out / f"frame_{i:04d}.png"
        if not cv2.imwrite(str(path), truth.image):
            raise OSError(f"cannot write {path}")
        frame = SequenceFrame(path, image_digest(truth.image), truth.rotation, truth.lateral,
                              truth.vertical, truth.y_m, truth.z_m, truth.vanishing_point)
        frames.append(frame)
        records.append({"file": path.name, "digest": frame.digest,
                        "rotation": truth.rotation.tolist(), "lateral": truth.lateral,
                        "vertical": truth.vertical, "y_m": truth.y_m, "z_m": truth.z_m,
                        "vanishing_point": truth.vanishing_point})
    (out / TRUTH_FILE).write_text(json.dumps(records, indent=1))
    return frames
