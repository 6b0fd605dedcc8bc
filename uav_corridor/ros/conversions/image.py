"""sensor_msgs/Image <-> arrays and sensor_msgs/CameraInfo <-> CameraModel.

cv_bridge is not installable here; this covers the encodings the project uses.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from sensor_msgs.msg import CameraInfo, Image

from uav_corridor.common.camera_model import CameraInfoError, CameraModel
from uav_corridor.ros.conversions.errors import MessageConversionError

#: encoding -> (numpy dtype, channels)
IMAGE_ENCODINGS: dict[str, tuple[np.dtype, int]] = {
    "bgr8": (np.dtype(np.uint8), 3),
    "rgb8": (np.dtype(np.uint8), 3),
    "mono8": (np.dtype(np.uint8), 1),
    "bgra8": (np.dtype(np.uint8), 4),
    "rgba8": (np.dtype(np.uint8), 4),
    "mono16": (np.dtype(np.uint16), 1),
    "16UC1": (np.dtype(np.uint16), 1),
}
#: encodings `image_to_array(..., as_bgr=True)` accepts (8-bit gray or colour)
BGR_ENCODINGS = frozenset({"mono8", "bgr8", "rgb8", "bgra8", "rgba8"})


def image_to_array(msg: Image, *, as_bgr: bool = False) -> np.ndarray:
    """sensor_msgs/Image -> HxW or HxWxC array in the message's channel order (a view when
    the layout allows). With `as_bgr`, what the vision pipeline takes: HxW mono8 or HxWx3
    BGR uint8 (RGB reordered, alpha dropped, 16-bit encodings refused)."""
    if as_bgr and msg.encoding not in BGR_ENCODINGS:
        raise MessageConversionError(
            f"image encoding '{msg.encoding}' is not supported by the vision pipeline "
            f"(one of {sorted(BGR_ENCODINGS)})")
    if msg.encoding not in IMAGE_ENCODINGS:
        raise MessageConversionError(f"unsupported image encoding '{msg.encoding}'")
    dtype, channels = IMAGE_ENCODINGS[msg.encoding]
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if height == 0 or width == 0:
        raise MessageConversionError(f"zero-size image {width}x{height}")
    row_bytes = width * channels * dtype.itemsize
    if step < row_bytes:
        raise MessageConversionError(f"image step {step} < width*channels*size {row_bytes}")
    data = msg.data
    if len(data) != step * height:
        raise MessageConversionError(
            f"image data is {len(data)} bytes, expected step*height = {step * height}")
    buf = np.frombuffer(data, dtype=np.uint8).reshape(height, step)[:, :row_bytes]
    if dtype.itemsize > 1:
        order = ">" if msg.is_bigendian else "<"
        arr = buf.copy().view(dtype.newbyteorder(order)).astype(dtype)
    else:
        arr = buf
    arr = arr.reshape(height, width, channels)
    if channels == 1:
        return arr[:, :, 0]
    if as_bgr and msg.encoding in ("rgb8", "rgba8"):
        return arr[:, :, 2::-1]
    return arr[:, :, :3] if as_bgr else arr


def array_to_image(array: np.ndarray, encoding: str, stamp: Time, frame_id: str) -> Image:
    """HxW or HxWxC array -> sensor_msgs/Image with the given encoding."""
    if encoding not in IMAGE_ENCODINGS:
        raise MessageConversionError(f"unsupported image encoding '{encoding}'")
    dtype, channels = IMAGE_ENCODINGS[encoding]
    arr = np.ascontiguousarray(array)
    got_channels = 1 if arr.ndim == 2 else arr.shape[2]
    if arr.dtype != dtype or got_channels != channels or arr.ndim not in (2, 3):
        raise MessageConversionError(
            f"array {arr.shape} {arr.dtype} does not match encoding {encoding}")
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(arr.shape[0]), int(arr.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = int(arr.shape[1] * channels * dtype.itemsize)
    msg.data = arr.tobytes()
    return msg


def camera_info_to_model(msg: CameraInfo) -> CameraModel:
    k = [float(v) for v in msg.k]
    if not any(k):
        raise MessageConversionError("CameraInfo K is all zero (uncalibrated camera)")
    try:
        return CameraModel(k[0], k[4], k[2], k[5], int(msg.width), int(msg.height),
                           tuple(float(d) for d in msg.d),
                           msg.distortion_model or "plumb_bob")
    except (ValueError, CameraInfoError) as exc:
        raise MessageConversionError(f"invalid CameraInfo: {exc}") from None


def model_to_camera_info(model: CameraModel, stamp: Time, frame_id: str) -> CameraInfo:
    msg = CameraInfo()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.width, msg.height = model.width, model.height
    msg.distortion_model = model.distortion_model
    msg.d = list(model.distortion)
    msg.k = model.K.ravel().tolist()
    msg.r = np.eye(3).ravel().tolist()
    msg.p = np.hstack((model.K, np.zeros((3, 1)))).ravel().tolist()
    return msg
