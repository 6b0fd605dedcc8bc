"""Camera frames for the bag benchmarks: the sim-rendered corridor of the sample bag with a
real sensor's noise, as 320x240 bgr8 Images."""

from __future__ import annotations

from typing import Any

import numpy as np

IMAGE_TOPIC, INFO_TOPIC, POSE_TOPIC = "/camera/image_raw", "/camera/camera_info", \
    "/mocap/uav/pose"


def camera_source(count: int) -> tuple[list[np.ndarray], Any]:
    """`count` camera frames and their CameraInfo: the sim-rendered corridor of the sample
    bag (evenly spread over the flight) when it is there, else `samples.corridor_image`."""
    from uav_corridor.bag.reader import read_messages
    from uav_corridor.ros.conversions.image import image_to_array
    from uav_corridor.tools.samples.messages import camera_info_message, corridor_image
    from uav_corridor.util.paths import bags_dir

    sample = bags_dir() / "corridor_flight.mcap"
    if not sample.exists():
        return ([sensor_noise(corridor_image(i), i) for i in range(count)],
                camera_info_message(0))
    images, info = [], None
    for topic, msg, _ in read_messages(sample, topics=[IMAGE_TOPIC, INFO_TOPIC]):
        if topic == IMAGE_TOPIC:
            images.append(image_to_array(msg))
        else:
            info = info or msg
    picks = np.linspace(0, len(images) - 1, min(count, len(images))).round().astype(int)
    return [sensor_noise(images[i], seed) for seed, i in enumerate(picks)], info


def sensor_noise(image: np.ndarray, seed: int, sigma: float = 2.0) -> np.ndarray:
    """A rendered frame with a real sensor's pixel noise: it compresses like a camera image
    (2-3x with zstd), not like a flat rendering (30x)."""
    noise = np.random.default_rng(seed).normal(0.0, sigma, image.shape)
    return np.clip(image + noise, 0, 255).astype(np.uint8)


def image(frame: np.ndarray, t_ns: int) -> Any:
    from uav_corridor.ros.conversions.image import array_to_image
    from uav_corridor.tools.samples.messages import stamp

    return array_to_image(frame, "bgr8", stamp(t_ns), "camera_optical_frame")
