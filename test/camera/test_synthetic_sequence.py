"""Synthetic frame directories: files, truth.json and digests that survive the PNG round trip."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from uav_corridor.camera.synthetic_sequence import TRUTH_FILE, image_digest, write_sequence
from uav_corridor.common.camera_model import CameraModel
from uav_corridor.vision.synthetic import CorridorScene
from uav_corridor.vision.validation import Case


def test_written_frames_carry_their_truth(tmp_path: Path) -> None:
    camera = CameraModel.from_fov(96, 72, 1.2)
    scene = CorridorScene(width_m=3.0, height_m=2.0)
    frames = write_sequence(tmp_path, camera, [Case(0.5, -0.25, noise="low"),
                                               Case(-0.2, 0.1, noise="none")], scene)
    assert [f.path.name for f in frames] == ["frame_0000.png", "frame_0001.png"]
    assert frames[0].lateral == 0.5 and frames[0].vertical == -0.25
    assert (frames[0].y_m, frames[0].z_m) == (0.75, -0.25)  # y_r * W / 2, z_r * H / 2
    for frame in frames:
        assert image_digest(cv2.imread(str(frame.path), cv2.IMREAD_COLOR)) == frame.digest
    assert frames[0].digest != frames[1].digest
    truth = json.loads((tmp_path / TRUTH_FILE).read_text())
    assert [t["file"] for t in truth] == ["frame_0000.png", "frame_0001.png"]
    np.testing.assert_allclose(truth[1]["rotation"], frames[1].rotation)
