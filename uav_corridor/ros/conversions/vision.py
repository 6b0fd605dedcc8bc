"""The vision pipeline's data between its stages: segments, vanishing point, rotation.

/vision/segments is a sensor_msgs/PointCloud2 used as a typed record array (a standard
message with a header that carries arrays): one "point" per segment, `height` 1, `width` N,
little-endian fields

    u0, v0, u1, v1   FLOAT64   end points, undistorted pixels
    label            INT8      vision.types.SegmentClass (orientation histogram class)
    support          INT8      vision.types.Axis the segment supports (-1: none)

(point_step 34, header = the image's). There are no x/y/z fields, so point-cloud viewers do
not draw it; /vision/segment_markers is the display form.
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import PointStamped, QuaternionStamped
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

from uav_corridor.ros.conversions.errors import MessageConversionError, require_finite
from uav_corridor.vision.types import SegmentSet

SEGMENT_DTYPE = np.dtype([("u0", "<f8"), ("v0", "<f8"), ("u1", "<f8"), ("v1", "<f8"),
                          ("label", "i1"), ("support", "i1")])
_SEGMENT_FIELDS = [PointField(name=name, offset=SEGMENT_DTYPE.fields[name][1],
                              datatype=PointField.FLOAT64 if name[0] in "uv"
                              else PointField.INT8, count=1)
                   for name in SEGMENT_DTYPE.names]


def segments_to_cloud(segments: SegmentSet, header: Header) -> PointCloud2:
    """A frame's SegmentSet -> /vision/segments (layout in the module docstring)."""
    records = np.empty(len(segments), SEGMENT_DTYPE)
    lines = np.asarray(segments.lines_px, float).reshape(-1, 4)
    for i, name in enumerate(("u0", "v0", "u1", "v1")):
        records[name] = lines[:, i]
    records["label"] = segments.labels
    records["support"] = segments.support
    return PointCloud2(header=header, height=1, width=len(records), fields=_SEGMENT_FIELDS,
                       is_bigendian=False, point_step=SEGMENT_DTYPE.itemsize,
                       row_step=SEGMENT_DTYPE.itemsize * len(records),
                       data=records.tobytes(), is_dense=True)


def cloud_to_segments(msg: PointCloud2) -> SegmentSet:
    """/vision/segments -> SegmentSet; raises when the layout is not the documented one."""
    layout = [(f.name, f.offset, f.datatype, f.count) for f in msg.fields]
    expected = [(f.name, f.offset, f.datatype, f.count) for f in _SEGMENT_FIELDS]
    if layout != expected or msg.is_bigendian or msg.point_step != SEGMENT_DTYPE.itemsize:
        raise MessageConversionError("segments cloud does not have the /vision/segments "
                                     "layout (u0 v0 u1 v1 float64, label support int8)")
    n = int(msg.width) * int(msg.height)
    if len(msg.data) != n * SEGMENT_DTYPE.itemsize:
        raise MessageConversionError(f"segments cloud has {len(msg.data)} bytes for {n} "
                                     f"segments of {SEGMENT_DTYPE.itemsize}")
    records = np.frombuffer(bytes(msg.data), SEGMENT_DTYPE)
    lines = np.column_stack([records[name] for name in ("u0", "v0", "u1", "v1")])
    require_finite(lines, "segment end points")
    return SegmentSet(lines.reshape(-1, 4), records["label"].copy(), records["support"].copy())


def vanishing_point_to_point(vp_px: tuple[float, float], header: Header) -> PointStamped:
    """Finite VP (u, v) pixels -> PointStamped (x = u, y = v, z = 0)."""
    msg = PointStamped(header=header)
    msg.point.x, msg.point.y = float(vp_px[0]), float(vp_px[1])
    return msg


def point_to_vanishing_point(msg: PointStamped) -> tuple[float, float]:
    p = msg.point
    u, v = require_finite(np.array([p.x, p.y]), "vanishing point")
    return float(u), float(v)


def rotation_to_quaternion(rotation: np.ndarray, header: Header) -> QuaternionStamped:
    """R_c_from_k (3x3) -> QuaternionStamped (x, y, z, w) in the camera optical frame."""
    x, y, z, w = Rotation.from_matrix(
        require_finite(np.asarray(rotation, float), "rotation")).as_quat()
    msg = QuaternionStamped(header=header)
    q = msg.quaternion
    q.x, q.y, q.z, q.w = float(x), float(y), float(z), float(w)
    return msg


def quaternion_to_rotation(msg: QuaternionStamped) -> np.ndarray:
    """QuaternionStamped -> 3x3 R_c_from_k; the quaternion must have unit norm."""
    q = msg.quaternion
    quat = require_finite(np.array([q.x, q.y, q.z, q.w]), "rotation quaternion")
    norm = float(np.linalg.norm(quat))
    if not math.isclose(norm, 1.0, abs_tol=1e-3):
        raise MessageConversionError(f"rotation quaternion has norm {norm:.4f}")
    return Rotation.from_quat(quat / norm).as_matrix()
