"""Camera frames for the report, with what the vision pipeline sees drawn on them."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import yaml

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.mission.flightlog import FlightLog
from uav_corridor.util.config import build
from uav_corridor.util.paths import config_file


def estimator_params(corridor_width_m: float, corridor_height_m: float) -> object:
    """The vanishing_point_node's estimator parameters (config file), with the corridor."""
    from uav_corridor.vision import EstimatorParams

    data = yaml.safe_load(config_file("vanishing_point_node.yaml").read_text())
    values = data["vanishing_point_node"]["ros__parameters"].get("estimator", {})
    values = {**values, "corridor_width_m": corridor_width_m,
              "corridor_height_m": corridor_height_m}
    return build(EstimatorParams, values)


def annotated_frames(log: FlightLog, images: Sequence[tuple[float, np.ndarray]],
                     count: int = 4, phase: str = "corridor") -> list[tuple[float, np.ndarray]]:
    """Up to `count` frames spread over `phase` (or the whole flight), each run through the
    vision library and drawn with its segments, VPs, principal lines and offsets."""
    from uav_corridor.vision import CorridorEstimator
    from uav_corridor.vision.overlay import draw

    if not images:
        return []
    spans = log.spans(phase)
    chosen = [(t, img) for t, img in images
              if any(s.start_s <= t < s.end_s for s in spans)] or list(images)
    picks = np.unique(np.linspace(0, len(chosen) - 1, min(count, len(chosen))).round()
                      .astype(int))
    camera = CameraModel.load(config_file("camera.yaml"))
    h, w = chosen[0][1].shape[:2]
    if (w, h) != (camera.width, camera.height):
        camera = camera.scaled(w, h)
    corridor = log.corridor
    estimator = CorridorEstimator(camera, estimator_params(corridor.width_m, corridor.height_m))
    out = []
    for i in picks:
        t, image = chosen[i]
        out.append((t, draw(image, estimator.estimate(image), camera)))
    return out
