"""Vision message conversions: segments as markers, VP, rotation, pose, offsets, images."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PointStamped, QuaternionStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from uav_corridor.ros.conversions import (
    MessageConversionError,
    array_to_image,
    corridor_offset_to_msg,
    corridor_pose_to_msg,
    image_to_vision_array,
    markers_to_segments,
    msg_to_rotation,
    msg_to_vanishing_point,
    principal_lines_to_markers,
    rotation_to_msg,
    segments_to_markers,
    vanishing_point_to_msg,
)
from uav_corridor.vision import CameraModel, PrincipalLine, Quadrant

CAMERA = CameraModel(200.0, 210.0, 159.5, 119.5, 320, 240)
HEADER = Header(stamp=Time(sec=12, nanosec=345), frame_id="camera_optical_frame")

coords = st.floats(-500.0, 800.0, allow_nan=False)


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 30), st.just(4)), elements=coords),
       st.data())
def test_segments_round_trip_through_markers(lines: np.ndarray, data: st.DataObject) -> None:
    labels = data.draw(arrays(np.int8, len(lines), elements=st.integers(0, 2)))
    msg = segments_to_markers(lines, labels, CAMERA, HEADER)
    assert [m.ns for m in msg.markers] == ["vertical", "horizontal", "diagonal"]
    assert all(m.header == HEADER and m.type == Marker.LINE_LIST for m in msg.markers)
    back, back_labels = markers_to_segments(msg, CAMERA)
    order = np.argsort(labels, kind="stable")  # markers group the segments by class
    np.testing.assert_allclose(back, lines[order], atol=1e-9)
    np.testing.assert_array_equal(back_labels, labels[order])


def test_marker_points_are_normalised_coordinates_on_the_unit_plane() -> None:
    msg = segments_to_markers(np.array([[159.5, 119.5, 359.5, 329.5]]), np.array([2]),
                              CAMERA, HEADER)
    pts = msg.markers[2].points
    assert [(p.x, p.y, p.z) for p in pts] == [(0.0, 0.0, 1.0), (1.0, 1.0, 1.0)]
    assert not msg.markers[0].points and not msg.markers[1].points


def bad_marker(**changes: object) -> MarkerArray:
    marker = Marker(ns="diagonal", type=Marker.LINE_LIST,
                    points=[Point(x=0.0, y=0.0, z=1.0), Point(x=0.1, y=0.1, z=1.0)])
    for key, value in changes.items():
        setattr(marker, key, value)
    return MarkerArray(markers=[marker])


@pytest.mark.parametrize(("msg", "match"), [
    (bad_marker(ns="walls"), "unknown segment marker namespace 'walls'"),
    (bad_marker(type=Marker.LINE_STRIP), "not a LINE_LIST"),
    (bad_marker(points=[Point(z=1.0)]), "odd number of points"),
    (bad_marker(points=[Point(z=1.0), Point(z=2.0)]), "z = 1 plane"),
    (bad_marker(points=[Point(x=float("nan"), z=1.0), Point(z=1.0)]), "non-finite"),
])
def test_bad_segment_markers_raise(msg: MarkerArray, match: str) -> None:
    with pytest.raises(MessageConversionError, match=match):
        markers_to_segments(msg, CAMERA)


def test_segments_and_labels_must_agree() -> None:
    with pytest.raises(MessageConversionError, match="2 segments but 1 labels"):
        segments_to_markers(np.zeros((2, 4)), np.zeros(1, np.int8), CAMERA, HEADER)


def test_vanishing_point_round_trip_and_nan() -> None:
    msg = vanishing_point_to_msg((170.25, 110.5), HEADER)
    assert msg.header == HEADER
    assert msg_to_vanishing_point(msg) == (170.25, 110.5)
    with pytest.raises(MessageConversionError, match="non-finite vanishing point"):
        msg_to_vanishing_point(PointStamped(point=Point(x=float("nan"))))


@settings(max_examples=50, deadline=None)
@given(st.tuples(*[st.floats(-3.0, 3.0)] * 3))
def test_rotation_round_trip(rotvec: tuple[float, float, float]) -> None:
    rotation = Rotation.from_rotvec(rotvec).as_matrix()
    msg = rotation_to_msg(rotation, HEADER)
    assert msg.header == HEADER
    np.testing.assert_allclose(msg_to_rotation(msg), rotation, atol=1e-12)


def test_rotation_with_a_bad_quaternion_raises() -> None:
    msg = QuaternionStamped()
    msg.quaternion.w = 0.0
    with pytest.raises(MessageConversionError, match=r"norm 0\.0000"):
        msg_to_rotation(msg)


def test_pose_orientation_is_the_camera_in_the_corridor_frame() -> None:
    r_c_from_k = Rotation.from_euler("xyz", [0.1, -0.2, 0.3]).as_matrix()
    msg = corridor_pose_to_msg((0.0, 0.4, -0.1), r_c_from_k, HEADER.stamp, "corridor")
    q = msg.pose.orientation
    np.testing.assert_allclose(Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix(),
                               r_c_from_k.T, atol=1e-12)
    assert (msg.pose.position.y, msg.pose.position.z) == (0.4, -0.1)
    assert msg.header.frame_id == "corridor"


def test_offset_message_layout() -> None:
    msg = corridor_offset_to_msg(0.25, -0.5, HEADER.stamp, "corridor")
    assert (msg.vector.x, msg.vector.y, msg.vector.z) == (0.0, 0.25, -0.5)
    with pytest.raises(MessageConversionError, match="non-finite offsets"):
        corridor_offset_to_msg(float("inf"), 0.0, HEADER.stamp, "corridor")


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
    out = image_to_vision_array(array_to_image(arr, encoding, HEADER.stamp, "cam"))
    assert out.shape == (4, 6, 3)
    assert out[2, 3].tolist() == expected


def test_mono8_stays_grey_and_16_bit_is_refused() -> None:
    grey = np.arange(24, dtype=np.uint8).reshape(4, 6)
    np.testing.assert_array_equal(
        image_to_vision_array(array_to_image(grey, "mono8", HEADER.stamp, "cam")), grey)
    with pytest.raises(MessageConversionError, match="not supported by the vision pipeline"):
        image_to_vision_array(array_to_image(grey.astype(np.uint16), "mono16", HEADER.stamp,
                                             "cam"))
