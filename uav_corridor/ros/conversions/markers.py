"""visualization_msgs/MarkerArray for display only: the vision's segments and principal lines.

End points travel as points on the z = 1 m plane of the camera optical frame (normalised
undistorted coordinates), so RViz/Foxglove draw them in the camera frame. Nothing in the
graph reads these back: /vision/segments (vision.py) carries the data.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.ros.conversions.errors import MessageConversionError
from uav_corridor.vision.types import PrincipalLine, SegmentSet

#: marker namespace of each SegmentClass value (VERTICAL, HORIZONTAL, DIAGONAL)
SEGMENT_NAMESPACES = ("vertical", "horizontal", "diagonal")
_SEGMENT_RGB = ((0.1, 0.5, 1.0), (0.1, 0.9, 0.1), (1.0, 0.2, 0.1))
PRINCIPAL_LINES_NAMESPACE = "principal_lines"
#: marker line width on the z = 1 m plane (about 1 px at f = 200 px)
MARKER_LINE_WIDTH = 0.005


def _line_marker(header: Header, ns: str, marker_id: int, rgb: tuple[float, float, float],
                 points_xy: np.ndarray) -> Marker:
    """A LINE_LIST marker through consecutive point pairs of (2M, 2) z = 1 coordinates."""
    marker = Marker(header=header, ns=ns, id=marker_id, type=Marker.LINE_LIST,
                    action=Marker.ADD)
    marker.pose.orientation.w = 1.0
    marker.scale.x = MARKER_LINE_WIDTH
    marker.color.r, marker.color.g, marker.color.b = rgb
    marker.color.a = 1.0
    marker.points = [Point(x=x, y=y, z=1.0) for x, y in points_xy.tolist()]
    return marker


def segments_to_markers(segments: SegmentSet, camera: CameraModel,
                        header: Header) -> MarkerArray:
    """A frame's segments -> one LINE_LIST per class (ns "vertical"/"horizontal"/"diagonal",
    id = class value, always all three, possibly empty), header = the image's."""
    lines = np.asarray(segments.lines_px, float).reshape(-1, 4)
    labels = np.asarray(segments.labels).reshape(-1)
    if len(labels) != len(lines):
        raise MessageConversionError(f"{len(lines)} segments but {len(labels)} labels")
    points = camera.normalise(lines.reshape(-1, 2)).reshape(-1, 4)
    return MarkerArray(markers=[
        _line_marker(header, ns, cls, _SEGMENT_RGB[cls], points[labels == cls].reshape(-1, 2))
        for cls, ns in enumerate(SEGMENT_NAMESPACES)])


def principal_lines_to_markers(lines: tuple[PrincipalLine | None, ...], camera: CameraModel,
                               header: Header) -> MarkerArray:
    """The four principal lines (PrincipalLine or None, by Quadrant) -> MarkerArray.

    Marker ns "principal_lines", id = quadrant: a 2-point LINE_LIST on the z = 1 plane, or a
    DELETE when that quadrant has no line in this frame.
    """
    markers = []
    for quadrant, line in enumerate(lines):
        if line is None:
            markers.append(Marker(header=header, ns=PRINCIPAL_LINES_NAMESPACE, id=quadrant,
                                  action=Marker.DELETE))
            continue
        points = camera.normalise(np.array(line.points_px, float))
        markers.append(_line_marker(header, PRINCIPAL_LINES_NAMESPACE, quadrant,
                                    (1.0, 0.85, 0.0), points))
    return MarkerArray(markers=markers)
