"""camera_node -> vanishing_point_node -> corridor_pose_node on synthetic frames with truth."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, PoseStamped, QuaternionStamped, Vector3Stamped
from rclpy.node import Node
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from visualization_msgs.msg import MarkerArray

from uav_corridor.camera.synthetic_sequence import SequenceFrame, image_digest, write_sequence
from uav_corridor.common.camera_model import CameraModel
from uav_corridor.ros import qos, topics
from uav_corridor.ros.camera_node import CameraNode
from uav_corridor.ros.conversions.image import image_to_array
from uav_corridor.ros.conversions.vision import (
    cloud_to_segments,
    quaternion_to_rotation,
    segments_to_cloud,
)
from uav_corridor.ros.corridor_pose_node import CorridorPoseNode
from uav_corridor.ros.testing import node_parameters
from uav_corridor.ros.vanishing_point_node import VanishingPointNode
from uav_corridor.ros.vision_scaffold import failure_counter
from uav_corridor.util.paths import config_file
from uav_corridor.vision import CorridorEstimator, FailureReason, SegmentSet
from uav_corridor.vision.synthetic import R_C_FROM_K_LEVEL
from uav_corridor.vision.validation import Case

#: The library's accuracy on these frames ("low" noise, docs/vision_nodes.md): rotation
#: within 0.25 deg and offsets within 0.05 measured; the tests allow some margin.
ROTATION_TOL_RAD = math.radians(1.0)
OFFSET_TOL = 0.08

CASES = [Case(0.3, -0.16, 0.05, 0.03, 0.1, "low", 1),
         Case(-0.5, 0.32, -0.08, -0.05, -0.12, "low", 2),
         Case(0.1, 0.48, 0.1, 0.08, 0.02, "low", 3)]


@pytest.fixture(scope="module")
def sequence(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[SequenceFrame]]:
    directory = tmp_path_factory.mktemp("corridor_frames")
    camera = CameraModel.load(config_file("camera.yaml"))
    return directory, write_sequence(directory, camera, CASES)


class Recorder:
    """Subscribes to the graph's outputs; maps image stamps to frame digests."""

    def __init__(self, context: Any, executor: Any) -> None:
        self.node = Node("vision_recorder", context=context)
        self.digests: dict[tuple[int, int], str] = {}
        self.msgs: dict[str, list[Any]] = {}
        self.node.create_subscription(Image, topics.CAMERA_IMAGE, self._on_image,
                                      qos.SENSOR_DATA)
        for name, msg_type, topic in (
                ("pose", PoseStamped, topics.CORRIDOR_POSE),
                ("offset", Vector3Stamped, topics.CORRIDOR_OFFSET),
                ("rotation", QuaternionStamped, topics.ROTATION),
                ("vp", PointStamped, topics.VANISHING_POINT),
                ("segments", PointCloud2, topics.SEGMENTS),
                ("markers", MarkerArray, topics.SEGMENT_MARKERS),
                ("lines", MarkerArray, topics.PRINCIPAL_LINES),
                ("debug", Image, topics.DEBUG_IMAGE)):
            self.msgs[name] = []
            qos_profile = qos.SENSOR_DATA if msg_type is Image else qos.STATE
            self.node.create_subscription(msg_type, topic, self.msgs[name].append, qos_profile)
        executor.add_node(self.node)

    def _on_image(self, msg: Image) -> None:
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        self.digests[key] = image_digest(image_to_array(msg))

    def frame_of(self, header: Any, frames: list[SequenceFrame]) -> SequenceFrame | None:
        digest = self.digests.get((header.stamp.sec, header.stamp.nanosec))
        return next((f for f in frames if f.digest == digest), None)

    def matched(self, name: str, frames: list[SequenceFrame]) -> list[tuple[Any, SequenceFrame]]:
        header = (lambda m: m.markers[0].header) if name in ("markers", "lines") else \
            (lambda m: m.header)
        pairs = [(m, self.frame_of(header(m), frames)) for m in list(self.msgs[name])]
        return [(m, f) for m, f in pairs if f is not None]


def start_graph(context: Any, executor: Any, directory: Path, **pose_overrides: object
                ) -> list[Node]:
    nodes = [CameraNode(context=context, parameter_overrides=node_parameters(
                 "camera_node", source=str(directory), rate_hz=15.0)),
             VanishingPointNode(context=context, parameter_overrides=node_parameters(
                 "vanishing_point_node", debug_image_rate_hz=2.0)),
             CorridorPoseNode(context=context, parameter_overrides=node_parameters(
                 "corridor_pose_node", **pose_overrides))]
    for node in nodes:
        executor.add_node(node)
    return nodes


def rotation_error_rad(a: np.ndarray, b: np.ndarray) -> float:
    return float(Rotation.from_matrix(a @ b.T).magnitude())


def test_graph_matches_truth_and_the_library(
        ros_context: Any, executor: Any, spin_until: Callable[..., bool],
        sequence: tuple[Path, list[SequenceFrame]]) -> None:
    directory, frames = sequence
    recorder = Recorder(ros_context, executor)
    # unrelated poses cycling and compared with the library frame by frame: no temporal gate
    # (test_corridor_pose_tracking.py plays a real sequence with it)
    start_graph(ros_context, executor, directory, tracking__enabled=False)

    def every_frame_seen() -> bool:
        seen = {f.digest for _, f in recorder.matched("offset", frames)}
        return len(seen) == len(frames) and len(recorder.matched("pose", frames)) >= 3

    assert spin_until(every_frame_seen, 60)
    camera = CameraModel.load(config_file("camera.yaml"))
    estimator = CorridorEstimator(camera)
    for offset, frame in recorder.matched("offset", frames):
        assert offset.header.frame_id == "corridor"
        assert abs(offset.vector.y - frame.lateral) < OFFSET_TOL
        assert abs(offset.vector.z - frame.vertical) < OFFSET_TOL
        direct = estimator.estimate(cv_image(frame))  # the library on the same pixels
        assert offset.vector.y == pytest.approx(direct.lateral, abs=1e-6)
        assert offset.vector.z == pytest.approx(direct.vertical, abs=1e-6)
    for rotation, frame in recorder.matched("rotation", frames):
        assert rotation.header.frame_id == "camera_optical_frame"
        assert rotation_error_rad(quaternion_to_rotation(rotation),
                                  frame.rotation) < ROTATION_TOL_RAD
    for vp, frame in recorder.matched("vp", frames):
        assert math.dist((vp.point.x, vp.point.y), frame.vanishing_point) < 2.0  # px
    for pose, frame in recorder.matched("pose", frames):
        p, q = pose.pose.position, pose.pose.orientation
        assert (p.x, p.y, p.z) == pytest.approx((0.0, frame.lateral, frame.vertical),
                                                abs=OFFSET_TOL)
        r_k_from_c = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
        assert rotation_error_rad(r_k_from_c.T, frame.rotation) < ROTATION_TOL_RAD
    cloud, frame = recorder.matched("segments", frames)[0]
    segments = cloud_to_segments(cloud)
    first = estimator.estimate_rotation(cv_image(frame))  # stage 1's data, exactly
    np.testing.assert_array_equal(segments.lines_px, first.segments)
    np.testing.assert_array_equal(segments.support, first.support)
    np.testing.assert_array_equal(segments.labels, first.labels)
    markers = recorder.matched("markers", frames)[0][0]  # display form: someone subscribed
    assert [m.ns for m in markers.markers] == ["vertical", "horizontal", "diagonal"]
    assert sum(len(m.points) for m in markers.markers) == 2 * len(segments)
    lines = recorder.matched("lines", frames)[0][0]
    assert sum(m.action == m.ADD for m in lines.markers) >= 3
    assert spin_until(lambda: recorder.msgs["debug"], 10)


def cv_image(frame: SequenceFrame) -> np.ndarray:
    import cv2

    return cv2.imread(str(frame.path), cv2.IMREAD_COLOR)


def test_metric_pose_when_the_corridor_size_is_set(
        ros_context: Any, executor: Any, spin_until: Callable[..., bool],
        sequence: tuple[Path, list[SequenceFrame]]) -> None:
    directory, frames = sequence
    recorder = Recorder(ros_context, executor)
    start_graph(ros_context, executor, directory, estimator__corridor_width_m=2.0,
                estimator__corridor_height_m=2.5)
    assert spin_until(lambda: len(recorder.matched("pose", frames)) >= 3, 60)
    for pose, frame in recorder.matched("pose", frames):
        p = pose.pose.position
        assert p.y == pytest.approx(frame.y_m, abs=OFFSET_TOL * 1.0)
        assert p.z == pytest.approx(frame.z_m, abs=OFFSET_TOL * 1.25)
    for offset, frame in recorder.matched("offset", frames):  # offsets stay normalised
        assert offset.vector.y == pytest.approx(frame.lateral, abs=OFFSET_TOL)


@pytest.mark.slow
def test_the_three_nodes_as_processes_deliver_the_pose(
        ros_context: Any, executor: Any, spin_until: Callable[..., bool],
        node_process: Callable[..., Any], sequence: tuple[Path, list[SequenceFrame]]) -> None:
    directory, frames = sequence
    recorder = Recorder(ros_context, executor)
    procs = [
        node_process("camera_node", "--params-file", str(config_file("camera_node.yaml")),
                     "-p", f"source:={directory}", "-p", "rate_hz:=15.0"),
        node_process("vanishing_point_node", "--params-file",
                     str(config_file("vanishing_point_node.yaml"))),
        node_process("corridor_pose_node", "--params-file",
                     str(config_file("corridor_pose_node.yaml"))),
    ]
    ok = spin_until(lambda: len(recorder.matched("pose", frames)) >= 3, 90)
    assert ok, "\n".join(f"--- {p.node} (alive={p.alive()}):\n{p.output()[-2000:]}"
                         for p in procs)
    for pose, frame in recorder.matched("pose", frames):
        assert pose.pose.position.y == pytest.approx(frame.lateral, abs=OFFSET_TOL)
        assert pose.pose.position.z == pytest.approx(frame.vertical, abs=OFFSET_TOL)
    assert all(p.alive() for p in procs)
    assert [p.stop() for p in procs] == [0, 0, 0]


def image_msg(encoding: str, width: int, height: int, data: bytes, step: int,
              sec: int = 1) -> Image:
    msg = Image(encoding=encoding, width=width, height=height, step=step, data=data)
    msg.header.stamp.sec = sec
    msg.header.frame_id = "camera_optical_frame"
    return msg


BAD_IMAGES = {
    "unsupported encoding": image_msg("mono16", 320, 240, bytes(320 * 240 * 2), 640),
    "unknown encoding": image_msg("yuv422", 320, 240, bytes(320 * 240 * 2), 640),
    "size mismatch": image_msg("bgr8", 320, 240, bytes(1000), 960),
    "zero size": image_msg("bgr8", 0, 0, b"", 0),
}


def vanishing_point_with_source(context: Any, executor: Any, **overrides: object
                                ) -> tuple[VanishingPointNode, Any, Any]:
    """The node under test and publishers of its image and camera_info inputs."""
    node = VanishingPointNode(
        context=context, parameter_overrides=node_parameters("vanishing_point_node", **overrides))
    source = Node("test_camera", context=context)
    for n in (node, source):
        executor.add_node(n)
    return (node, source.create_publisher(Image, topics.CAMERA_IMAGE, qos.SENSOR_DATA),
            source.create_publisher(CameraInfo, topics.CAMERA_INFO, qos.SENSOR_DATA))


@pytest.mark.parametrize("case", sorted(BAD_IMAGES))
def test_vanishing_point_node_counts_and_skips_bad_images(
        ros_context: Any, executor: Any, spin_until: Callable[..., bool],
        sequence: tuple[Path, list[SequenceFrame]], case: str) -> None:
    node, image_pub, info_pub = vanishing_point_with_source(ros_context, executor)
    counters = node.diagnostics.health.counters

    def bad_counted() -> bool:
        image_pub.publish(BAD_IMAGES[case])
        info_pub.publish(CameraInfo(width=320, height=240))  # K all zero
        return counters["bad input"] >= 1 and counters["bad camera_info"] >= 1

    assert spin_until(bad_counted, 20)
    assert counters["processed"] == 0
    good = cv_image(sequence[1][0])
    ok_msg = image_msg("bgr8", 320, 240, good.tobytes(), 960, sec=2)
    assert spin_until(lambda: image_pub.publish(ok_msg) or counters["processed"] >= 1, 20)
    assert node.tracker.source == "parameters"  # no valid CameraInfo: the fallback camera


def test_vanishing_point_node_waits_for_camera_info_then_uses_it(
        ros_context: Any, executor: Any, spin_until: Callable[..., bool],
        sequence: tuple[Path, list[SequenceFrame]]) -> None:
    node, image_pub, info_pub = vanishing_point_with_source(ros_context, executor,
                                                            camera_info_wait_s=30.0)
    counters = node.diagnostics.health.counters
    good = image_msg("bgr8", 320, 240, cv_image(sequence[1][0]).tobytes(), 960)
    assert spin_until(lambda: image_pub.publish(good) or
                      counters["waiting for camera_info"] >= 2, 20)
    assert counters["processed"] == 0
    from uav_corridor.ros.conversions.image import model_to_camera_info

    info = model_to_camera_info(CameraModel.load(config_file("camera.yaml")),
                                good.header.stamp, "camera_optical_frame")
    assert spin_until(lambda: info_pub.publish(info) or image_pub.publish(good) or
                      counters["processed"] >= 1, 20)
    assert node.tracker.source == "camera_info"


def test_corridor_pose_node_counts_and_skips_bad_inputs(
        ros_context: Any, executor: Any, spin_until: Callable[..., bool]) -> None:
    node = CorridorPoseNode(context=ros_context, parameter_overrides=node_parameters(
        "corridor_pose_node"))
    executor.add_node(node)
    source = Node("bad_vision", context=ros_context)
    executor.add_node(source)
    pubs = {name: source.create_publisher(t, topic, qos.STATE) for name, t, topic in (
        ("segments", PointCloud2, topics.SEGMENTS), ("vp", PointStamped, topics.VANISHING_POINT),
        ("rotation", QuaternionStamped, topics.ROTATION))}
    counters = node.diagnostics.health.counters
    sent = []

    level = Rotation.from_matrix(R_C_FROM_K_LEVEL).as_quat()  # looking down the corridor

    def frame(sec: int, bad_layout: bool = False, quat: Any = level) -> None:
        vp, rot = PointStamped(), QuaternionStamped()
        vp.header.stamp.sec = rot.header.stamp.sec = sec
        cloud = segments_to_cloud(SegmentSet(np.zeros((0, 4)), np.zeros(0, np.int8),
                                             np.zeros(0, np.int8)), vp.header)
        if bad_layout:
            cloud.point_step = 33
        q = rot.quaternion
        q.x, q.y, q.z, q.w = (float(v) for v in quat)
        pubs["segments"].publish(cloud)
        pubs["vp"].publish(vp)
        pubs["rotation"].publish(rot)
        sent.append(sec)

    assert spin_until(lambda: all(p.get_subscription_count() for p in pubs.values()), 20)
    frame(1, bad_layout=True)
    frame(2, quat=(0.0, 0.0, 0.0, 0.0))
    assert spin_until(lambda: counters["bad input"] >= 2, 20)
    frame(3)  # well formed but empty: the library reports no estimate, nothing is published
    assert spin_until(lambda: counters["failed"] >= 1, 20)
    frame(4, quat=(0.0, 0.0, 0.0, 1.0))  # corridor axis across the image: no VP ahead
    assert spin_until(lambda: counters["failed"] + counters["internal errors"] >= 2, 20)
    frame(5)  # the node is still up and pairing
    assert spin_until(lambda: counters["paired"] == 5, 20)
    assert counters["processed"] == 0


def test_a_frozen_camera_behind_a_live_encoder_gives_no_output(
        ros_context: Any, executor: Any, spin_until: Callable[..., bool],
        sequence: tuple[Path, list[SequenceFrame]]) -> None:
    """R8: the same picture, re-sent on time, stops the vision after the frames-and-seconds
    thresholds and is counted as "frozen"; a changing picture resumes it at once."""
    node, image_pub, _ = vanishing_point_with_source(
        ros_context, executor, frozen__max_unchanged_frames=5, frozen__min_unchanged_s=0.2)
    listener = Node("vp_listener", context=ros_context)
    executor.add_node(listener)
    vps: list[PointStamped] = []
    listener.create_subscription(PointStamped, topics.VANISHING_POINT, vps.append, qos.STATE)
    counters = node.diagnostics.health.counters
    frames = [cv_image(f) for f in sequence[1]]
    stamp = iter(range(10**6))

    def send(image: np.ndarray) -> None:
        t = next(stamp) * 0.1  # 10 Hz on the frames' own clock
        msg = image_msg("bgr8", 320, 240, image.tobytes(), 960, sec=int(t))
        msg.header.stamp.nanosec = round((t % 1) * 1e9)
        image_pub.publish(msg)

    frozen = failure_counter(FailureReason.FROZEN)
    assert spin_until(lambda: send(frames[0]) or counters[frozen] >= 3, 30)
    assert node.status_problem(0.0) == "camera frozen"
    processed, published = counters["processed"], len(vps)
    assert processed <= 6 and published <= 6  # 5 repeats pass, then nothing is estimated
    live = itertools.cycle(frames[1:3])  # a changing picture again
    assert spin_until(lambda: send(next(live)) or counters["processed"] >= processed + 3, 30)
    assert node.status_problem(0.0) is None
    assert spin_until(lambda: len(vps) > published, 10)
