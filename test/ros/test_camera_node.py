"""camera_node in-process: image directories, a live MJPEG stream, sim time, diagnostics."""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image

from uav_corridor.camera.mjpeg import MjpegServer
from uav_corridor.camera.sources import SourceSpecError
from uav_corridor.common.camera_model import CameraInfoError
from uav_corridor.ros import qos, topics
from uav_corridor.ros.camera_node import CameraNode
from uav_corridor.ros.conversions.image import image_to_array
from uav_corridor.ros.conversions.stamps import stamp_to_s
from uav_corridor.ros.testing import node_parameters


class Listener:
    """A test node collecting the camera's images, camera infos and diagnostics."""

    def __init__(self, context: Any, executor: Any) -> None:
        self.node = Node("camera_listener", context=context)
        self.images: list[Image] = []
        self.infos: list[CameraInfo] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.node.create_subscription(Image, topics.CAMERA_IMAGE, self.images.append,
                                      qos.SENSOR_DATA)
        self.node.create_subscription(CameraInfo, topics.CAMERA_INFO, self.infos.append,
                                      qos.SENSOR_DATA)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                      self.diagnostics.append, qos.DIAGNOSTICS)
        executor.add_node(self.node)

    def status_values(self) -> dict[str, str]:
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == "camera_node":
                    return {kv.key: kv.value for kv in status.values} | {
                        "_level": str(status.level[0]), "_message": status.message}
        return {}


def make_camera(executor: Any, context: Any, use_sim_time: bool = False,
                **overrides: object) -> CameraNode:
    params = node_parameters("camera_node", **overrides)
    node = CameraNode(context=context, parameter_overrides=[
        *params, Parameter("use_sim_time", value=use_sim_time)])
    executor.add_node(node)
    return node


@pytest.fixture
def listener(ros_context: Any, executor: Any) -> Listener:
    return Listener(ros_context, executor)


@pytest.fixture
def frames_dir(tmp_path: Path) -> Path:
    """frame_1..frame_12 (natural order) at levels 10, 20, ..., 120, 320x240."""
    for i in range(1, 13):
        cv2.imwrite(str(tmp_path / f"frame_{i}.png"), np.full((240, 320, 3), 10 * i, np.uint8))
    return tmp_path


def levels(images: list[Image]) -> list[int]:
    return [round(float(image_to_array(m).mean())) for m in images]


def test_image_directory_is_published_in_order_with_camera_info(
        ros_context: Any, executor: Any, listener: Listener, spin_until: Callable[..., bool],
        frames_dir: Path) -> None:
    make_camera(executor, ros_context, source=str(frames_dir), rate_hz=30.0, loop=True)
    assert spin_until(lambda: len(listener.images) >= 30 and len(listener.infos) >= 30, 30)
    index = [level // 10 - 1 for level in levels(listener.images)]
    assert set(index) == set(range(12))
    # natural order (frame_2 before frame_10), looping; a frame dropped on a loaded machine is
    # a step of 2 or 3, while name order (1, 10, 11, 12, 2, ...) or going back would not be
    steps = [(b - a) % 12 for a, b in itertools.pairwise(index)]
    assert all(1 <= step <= 3 for step in steps), index
    image = listener.images[-1]
    info = next(m for m in listener.infos if m.header.stamp == image.header.stamp)
    assert (image.encoding, image.width, image.height) == ("bgr8", 320, 240)
    assert image.header.frame_id == info.header.frame_id == "camera_optical_frame"
    stamps = [stamp_to_s(m.header.stamp) for m in listener.images]
    assert stamps == sorted(stamps) and stamps[0] > 0
    assert list(info.k) == [200.0, 0.0, 159.5, 0.0, 200.0, 119.5, 0.0, 0.0, 1.0]


def test_directory_without_loop_ends_and_reports_it(
        ros_context: Any, executor: Any, listener: Listener, spin_until: Callable[..., bool],
        frames_dir: Path) -> None:
    make_camera(executor, ros_context, source=str(frames_dir), rate_hz=100.0, loop=False)

    def ended() -> bool:  # the state and the counts of one diagnostics message
        values = listener.status_values()
        return values.get("state") == "source ended" and \
            int(values["published count"]) + int(values["dropped count"]) == 12

    assert spin_until(ended, 20)
    assert listener.status_values()["_level"] == "0"
    assert levels(listener.images) == sorted(levels(listener.images))


def test_mono8_resized_output_and_scaled_camera_info(
        ros_context: Any, executor: Any, listener: Listener, spin_until: Callable[..., bool],
        frames_dir: Path) -> None:
    make_camera(executor, ros_context, source=str(frames_dir / "frame_5.png"),
                output__encoding="mono8", output__width=160, output__height=120)
    assert spin_until(lambda: listener.images and listener.infos, 10)
    image, info = listener.images[0], listener.infos[0]
    assert (image.encoding, image.width, image.height, image.step) == ("mono8", 160, 120, 160)
    assert levels([image]) == [50]
    assert (info.width, info.height) == (160, 120)
    assert info.k[0] == pytest.approx(100.0) and info.k[2] == pytest.approx(79.5)


def test_unreadable_files_are_skipped_and_counted(
        ros_context: Any, executor: Any, listener: Listener, spin_until: Callable[..., bool],
        frames_dir: Path) -> None:
    (frames_dir / "frame_3.png").write_bytes(b"\x89PNG not really")
    make_camera(executor, ros_context, source=str(frames_dir), rate_hz=100.0, loop=False)

    def ended() -> bool:  # frames captured before the executor spun are dropped, not queued
        values = listener.status_values()
        return values.get("state") == "source ended" and \
            int(values["published count"]) + int(values["dropped count"]) == 11

    assert spin_until(ended, 20)
    assert 30 not in levels(listener.images)
    assert listener.status_values()["unreadable files count"] == "1"


@pytest.fixture
def mjpeg(tcp_port: int) -> Iterator[MjpegServer]:
    """A live stream at ~60 Hz of frames whose grey level is `level[0]`."""
    server = MjpegServer(port=tcp_port).start()
    stop = threading.Event()
    server.level = [90]  # type: ignore[attr-defined]

    def feed() -> None:
        while not stop.is_set():
            server.publish(np.full((240, 320, 3), server.level[0], np.uint8))
            time.sleep(1 / 60)

    thread = threading.Thread(target=feed, daemon=True)
    thread.start()
    yield server
    stop.set()
    thread.join()
    server.close()


def test_opens_a_live_mjpeg_stream(ros_context: Any, executor: Any, listener: Listener,
                                   spin_until: Callable[..., bool], mjpeg: MjpegServer) -> None:
    make_camera(executor, ros_context, source=mjpeg.url)
    assert spin_until(lambda: len(listener.images) >= 5, 20)
    assert abs(levels(listener.images[-1:])[0] - 90) <= 2
    mjpeg.level[0] = 200  # type: ignore[attr-defined]
    assert spin_until(lambda: abs(levels(listener.images[-1:])[0] - 200) <= 2, 10)
    assert spin_until(lambda: listener.status_values().get("state") == "streaming", 5)
    assert listener.status_values()["_level"] == "0"


def test_unreachable_stream_is_reported_and_the_node_stays_up(
        ros_context: Any, executor: Any, listener: Listener, spin_until: Callable[..., bool],
        tcp_port: int) -> None:
    node = make_camera(executor, ros_context, source=f"http://127.0.0.1:{tcp_port}/stream.mjpg",
                       reopen_initial_s=0.05, reopen_max_s=0.1, capture__timeout_s=0.5)

    def reported() -> bool:
        values = listener.status_values()
        return values.get("_level") == "1" and int(values.get("open failures count", 0)) >= 2

    assert spin_until(reported, 20)
    assert "cannot open stream" in listener.status_values()["last error"]
    assert node.grabber.frames.get() is None
    assert not listener.images


def test_stamps_follow_sim_time(ros_context: Any, executor: Any, listener: Listener,
                                spin_until: Callable[..., bool], frames_dir: Path) -> None:
    clock_pub = listener.node.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
    make_camera(executor, ros_context, source=str(frames_dir), rate_hz=50.0,
                use_sim_time=True)
    sim_s = 1234.5

    def clock_ticks() -> bool:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = int(sim_s), int((sim_s % 1) * 1e9)
        clock_pub.publish(msg)
        return any(stamp_to_s(m.header.stamp) == pytest.approx(sim_s) for m in listener.images)

    assert spin_until(clock_ticks, 20)


def test_bad_source_and_camera_info_fail_at_start(ros_context: Any, tmp_path: Path) -> None:
    with pytest.raises(SourceSpecError, match="not a device, URL, existing file"):
        CameraNode(context=ros_context,
                   parameter_overrides=[Parameter("source", value=str(tmp_path / "nope.avi"))])
    with pytest.raises(CameraInfoError, match="cannot read camera_info"):
        CameraNode(context=ros_context, parameter_overrides=[
            Parameter("source", value=str(tmp_path)),
            Parameter("camera_info_url", value=str(tmp_path / "missing.yaml"))])


@pytest.mark.parametrize(("args", "message"), [
    (["-p", "source:=/nope/x.avi"], "SourceSpecError: source '/nope/x.avi' is not a device"),
    (["-p", "output.encoding:=rgb8"], "encoding must be one of"),
])
def test_bad_configuration_is_a_one_line_error(node_process: Callable[..., Any],
                                               args: list[str], message: str) -> None:
    proc = node_process("camera_node", *args)
    assert proc.proc.wait(60) == 2
    lines = proc.output().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("camera_node: error: ")
    assert message in lines[0]
