"""Vision message conversions: segment clouds and markers, VP, rotation, pose, offsets, images."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PointStamped, QuaternionStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header
from visualization_msgs.msg import Marker

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.common.measurements import CorridorOffsetMeasurement
from uav_corridor.ros.conversions.errors import MessageConversionError
from uav_corridor.ros.conversions.image import array_to_image, image_to_array
from uav_corridor.ros.conversions.markers import principal_lines_to_markers, segments_to_markers
from uav_corridor.ros.conversions.pose import corridor_pose_to_pose
from uav_corridor.ros.conversions.vector import offset_to_vector3, vector3_to_offset
from uav_corridor.ros.conversions.vision import (
    cloud_to_segments,
    point_to_vanishing_point,
    quaternion_to_rotation,
    rotation_to_quaternion,
    segments_to_cloud,
    vanishing_point_to_point,
)
from uav_corridor.vision import InvalidSegmentsError, PrincipalLine, Quadrant, SegmentSet

CAMERA = CameraModel(200.0, 210.0, 159.5, 119.5, 320, 240)
HEADER = Header(stamp=Time(sec=12, nanosec=345), frame_id="camera_optical_frame")

coords = st.floats(-500.0, 800.0, allow_nan=False)


def segment_sets(max_n: int = 30) -> st.SearchStrategy[SegmentSet]:
    return st.integers(0, max_n).flatmap(lambda n: st.builds(
        SegmentSet, arrays(np.float64, (n, 4), elements=coords),
        arrays(np.int8, n, elements=st.integers(0, 2)),
        arrays(np.int8, n, elements=st.integers(-1, 2))))


@settings(max_examples=50, deadline=None)
@given(segment_sets())
def test_segments_round_trip_exactly_through_the_cloud(segments: SegmentSet) -> None:
    msg = segments_to_cloud(segments, HEADER)
    assert msg.header == HEADER and (msg.height, msg.width) == (1, len(segments))
    back = cloud_to_segments(msg)
    np.testing.assert_array_equal(back.lines_px, segments.lines_px)
    np.testing.assert_array_equal(back.labels, segments.labels)
    np.testing.assert_array_equal(back.support, segments.support)


def test_cloud_layout_is_the_documented_one() -> None:
    msg = segments_to_cloud(SegmentSet(np.array([[1.0, 2.0, 3.0, 4.0]]), np.array([2], np.int8),
                                       np.array([-1], np.int8)), HEADER)
    assert [(f.name, f.offset, f.datatype) for f in msg.fields] == [
        ("u0", 0, PointField.FLOAT64), ("v0", 8, PointField.FLOAT64),
        ("u1", 16, PointField.FLOAT64), ("v1", 24, PointField.FLOAT64),
        ("label", 32, PointField.INT8), ("support", 33, PointField.INT8)]
    assert msg.point_step == 34 and not msg.is_bigendian
    assert struct.unpack("<4dbb", bytes(msg.data)) == (1.0, 2.0, 3.0, 4.0, 2, -1)


def _cloud(**changes: object) -> PointCloud2:
    msg = segments_to_cloud(SegmentSet(np.zeros((2, 4)), np.zeros(2, np.int8),
                                       np.zeros(2, np.int8)), HEADER)
    for key, value in changes.items():
        setattr(msg, key, value)
    return msg


@pytest.mark.parametrize(("changes", "match"), [
    ({"fields": [PointField(name="x", offset=0, datatype=PointField.FLOAT32, count=1)]},
     "layout"),
    ({"is_bigendian": True}, "layout"),
    ({"width": 3}, "68 bytes for 3 segments"),
    ({"data": struct.pack("<4dbb", math.nan, 0, 0, 0, 0, 0) * 2}, "non-finite segment"),
])
def test_bad_segment_clouds_raise(changes: dict, match: str) -> None:
    with pytest.raises(MessageConversionError, match=match):
        cloud_to_segments(_cloud(**changes))


def test_segment_set_shapes_must_agree() -> None:
    with pytest.raises(InvalidSegmentsError, match="must be"):
        SegmentSet(np.zeros((2, 4)), np.zeros(1, np.int8), np.zeros(2, np.int8))


def test_marker_points_are_normalised_coordinates_on_the_unit_plane() -> None:
    segments = SegmentSet(np.array([[159.5, 119.5, 359.5, 329.5]]), np.array([2], np.int8),
                          np.array([0], np.int8))
    msg = segments_to_markers(segments, CAMERA, HEADER)
    assert [m.ns for m in msg.markers] == ["vertical", "horizontal", "diagonal"]
    assert all(m.header == HEADER and m.type == Marker.LINE_LIST for m in msg.markers)
    pts = msg.markers[2].points
    assert [(p.x, p.y, p.z) for p in pts] == [(0.0, 0.0, 1.0), (1.0, 1.0, 1.0)]
    assert not msg.markers[0].points and not msg.markers[1].points


def test_vanishing_point_round_trip_and_nan() -> None:
    msg = vanishing_point_to_point((170.25, 110.5), HEADER)
    assert msg.header == HEADER
    assert point_to_vanishing_point(msg) == (170.25, 110.5)
    with pytest.raises(MessageConversionError, match="non-finite vanishing point"):
        point_to_vanishing_point(PointStamped(point=Point(x=float("nan"))))


@settings(max_examples=50, deadline=None)
@given(st.tuples(*[st.floats(-3.0, 3.0)] * 3))
def test_rotation_round_trip(rotvec: tuple[float, float, float]) -> None:
    rotation = Rotation.from_rotvec(rotvec).as_matrix()
    msg = rotation_to_quaternion(rotation, HEADER)
    assert msg.header == HEADER
    np.testing.assert_allclose(quaternion_to_rotation(msg), rotation, atol=1e-12)


def test_rotation_with_a_bad_quaternion_raises() -> None:
    msg = QuaternionStamped()
    msg.quaternion.w = 0.0
    with pytest.raises(MessageConversionError, match=r"norm 0\.0000"):
        quaternion_to_rotation(msg)


def test_pose_orientation_is_the_camera_in_the_corridor_frame() -> None:
    r_c_from_k = Rotation.from_euler("xyz", [0.1, -0.2, 0.3]).as_matrix()
    msg = corridor_pose_to_pose((0.0, 0.4, -0.1), r_c_from_k, HEADER.stamp, "corridor")
    q = msg.pose.orientation
    np.testing.assert_allclose(Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix(),
                               r_c_from_k.T, atol=1e-12)
    assert (msg.pose.position.y, msg.pose.position.z) == (0.4, -0.1)
    assert msg.header.frame_id == "corridor"


def test_offset_message_layout_and_round_trip() -> None:
    msg = offset_to_vector3(0.25, -0.5, Time(sec=12, nanosec=500_000_000), "corridor")
    assert (msg.vector.x, msg.vector.y, msg.vector.z) == (0.0, 0.25, -0.5)
    assert msg.header.frame_id == "corridor"
    assert vector3_to_offset(msg) == CorridorOffsetMeasurement(12.5, 0.25, -0.5)
    with pytest.raises(MessageConversionError, match="non-finite offsets"):
        offset_to_vector3(float("inf"), 0.0, HEADER.stamp, "corridor")


def test_principal_lines_add_or_delete_per_quadrant() -> None:
    line = PrincipalLine(Quadrant.RIGHT_FLOOR, 0.6, 5, 3.0, ((159.5, 119.5), (359.5, 329.5)))
    msg = principal_lines_to_markers((None, line, None, None), CAMERA, HEADER)
    assert [m.action for m in msg.markers] == [Marker.DELETE, Marker.ADD, Marker.DELETE,
                                               Marker.DELETE]
    assert [m.id for m in msg.markers] == [0, 1, 2, 3]
    assert [(p.x, p.y, p.z) for p in msg.markers[1].points] == [(0.0, 0.0, 1.0),
                                                                (1.0, 1.0, 1.0)]


@pytest.mark.parametrize(("encoding", "pixel", "expected"), [
    ("bgr8", [10, 20, 30], [10, 20, 30]), ("rgb8", [10, 20, 30], [30, 20, 10]),
    ("bgra8", [10, 20, 30, 40], [10, 20, 30]), ("rgba8", [10, 20, 30, 40], [30, 20, 10]),
])
def test_vision_images_are_bgr(encoding: str, pixel: list[int], expected: list[int]) -> None:
    arr = np.tile(np.array(pixel, np.uint8), (4, 6, 1))
    out = image_to_array(array_to_image(arr, encoding, HEADER.stamp, "cam"), as_bgr=True)
    assert out.shape == (4, 6, 3)
    assert out[2, 3].tolist() == expected


def test_mono8_stays_grey_and_16_bit_is_refused() -> None:
    grey = np.arange(24, dtype=np.uint8).reshape(4, 6)
    np.testing.assert_array_equal(
        image_to_array(array_to_image(grey, "mono8", HEADER.stamp, "cam"), as_bgr=True), grey)
    with pytest.raises(MessageConversionError, match="not supported by the vision pipeline"):
        image_to_array(array_to_image(grey.astype(np.uint16), "mono16", HEADER.stamp, "cam"),
                       as_bgr=True)
