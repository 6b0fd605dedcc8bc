"""Every node's message callbacks under bad input, with the real node spinning in-process.

For each input of each node: publish hostile messages (NaN/inf, wrong sizes and encodings,
empty arrays, zero or non-unit quaternions, absurd stamps) one at a time; after each one the
node must still spin (an exception escaping a callback would come out of `spin_once`) and
must have counted it (its health counters); then a good message must still be processed.
"""

from __future__ import annotations

import collections
import functools
import math
import socket
import struct
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, PoseStamped, QuaternionStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, Joy, PointCloud2

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.image import array_to_image, model_to_camera_info
from uav_corridor.ros.conversions.stamps import s_to_stamp
from uav_corridor.ros.conversions.vision import (
    cloud_to_segments,
    rotation_to_quaternion,
    segments_to_cloud,
    vanishing_point_to_point,
)
from uav_corridor.ros.testing import node_parameters
from uav_corridor.tools.fuzz.engine import mutate_bytes
from uav_corridor.tools.samples.messages import corridor_image
from uav_corridor.util.paths import config_file
from uav_corridor.vision import CorridorEstimator
from uav_corridor.vision.synthetic import render_corridor

pytestmark = pytest.mark.timeout(180)

BAD = (math.nan, math.inf, -math.inf)
HUGE = 1e308
#: stamps a clock never gives: epoch start, far future, negative, last nanosecond
ABSURD_STAMPS = ((0, 0), (2**31 - 1, 999_999_999), (-2**31, 0), (-1, 999_999_999))


class Peer:
    """The test's side of the graph: publishers to the node, subscriptions to its outputs."""

    def __init__(self, context: Any, executor: Any, spin_until: Callable[..., bool],
                 node: Node) -> None:
        self.node, self.spin_until = node, spin_until
        self.peer = Node("fuzz_peer", context=context)
        executor.add_node(node)
        executor.add_node(self.peer)
        self.received: dict[str, list[Any]] = collections.defaultdict(list)

    def publisher(self, msg_type: type, topic: str, profile: Any) -> Any:
        pub = self.peer.create_publisher(msg_type, topic, profile)
        assert self.spin_until(lambda: pub.get_subscription_count() > 0, 10.0), topic
        return pub

    def listen(self, msg_type: type, topic: str, profile: Any) -> list[Any]:
        self.peer.create_subscription(msg_type, topic, self.received[topic].append, profile)
        return self.received[topic]

    def counter(self, key: str) -> int:
        return self.node.diagnostics.health.counters[key]

    def counted(self, keys: Iterable[str]) -> int:
        return sum(self.counter(k) for k in keys)

    def feed(self, pub: Any, messages: Iterable[Any], keys: Iterable[str],
             fuzz_cases: collections.Counter, name: str) -> int:
        """Publish each message and wait until one of `keys` counted it; returns the cases."""
        keys = tuple(keys)
        n = 0
        for msg in messages:
            before = self.counted(keys)
            pub.publish(msg)
            assert self.spin_until(lambda b=before: self.counted(keys) > b, 10.0), \
                f"{name}: message not counted in {keys}: {msg!r}"[:600]
            n += 1
        fuzz_cases[f"{name} (node callback)"] += n
        return n


def start(context: Any, executor: Any, spin_until: Callable[..., bool], node_cls: type,
          name: str, **overrides: Any) -> Peer:
    """The node `node_cls` with config/<name>.yaml (+ overrides) and the test's peer node."""
    node = node_cls(context=context, parameter_overrides=node_parameters(name, **overrides))
    return Peer(context, executor, spin_until, node)


def stamp_variants(make: Callable[[], Any], stamps: Iterable[tuple[int, int]] = ABSURD_STAMPS
                   ) -> list[Any]:
    out = []
    for sec, nanosec in stamps:
        msg = make()
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        out.append(msg)
    return out


def pose(x: float = 0.0, y: float = 0.0, z: float = 1.0, q: tuple = (0.0, 0.0, 0.0, 1.0),
         t_s: float = 1.0) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = s_to_stamp(t_s)
    msg.header.frame_id = "world"
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = x, y, z
    o.x, o.y, o.z, o.w = q
    return msg


def bad_poses() -> list[PoseStamped]:
    out = [pose(q=(HUGE, 0.0, 0.0, 1.0))]
    for value in BAD:
        out += [pose(x=value), pose(z=value), pose(q=(value, 0.0, 0.0, 1.0))]
    out += [pose(q=(0.0, 0.0, 0.0, 0.0)), pose(q=(0.0, 0.0, 0.0, 2.0)),
            pose(q=(1e-9, 0.0, 0.0, 0.0))]
    return out


def joy(axes: list[float], buttons: list[int]) -> Joy:
    msg = Joy()
    msg.axes, msg.buttons = axes, buttons
    return msg


def bad_joys() -> list[Joy]:
    out = [joy([], []), joy([0.0] * 3, [1]), joy([0.0] * 5, [1]), joy([0.0] * 4, []),
           joy([0.0] * 200, [1] * 200)]
    for value in BAD:
        for i in range(4):
            axes = [0.0, 0.0, 0.0, 0.5]
            axes[i] = value
            out.append(joy(axes, [1]))
    return out


def offset(y: float, z: float, t_s: float = 1.0) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp = s_to_stamp(t_s)
    msg.vector.y, msg.vector.z = y, z
    return msg


def bad_offsets(limit_checked: bool) -> list[Vector3Stamped]:
    out = [offset(v, 0.0) for v in BAD] + [offset(0.0, v) for v in BAD]
    if limit_checked:
        out += [offset(HUGE, 0.0), offset(0.0, -5.0)]
    return out


# --- velocity_observer -----------------------------------------------------------------------

def test_velocity_observer_callbacks(ros_context: Any, executor: Any,
                                     spin_until: Callable[..., bool],
                                     fuzz_cases: collections.Counter) -> None:
    from uav_corridor.ros.velocity_observer import VelocityObserver

    peer = start(ros_context, executor, spin_until,
                 VelocityObserver, "velocity_observer", vision__enabled=True,
                 command__enabled=True)
    odometry = peer.listen(Odometry, topics.ODOMETRY, qos.STATE)
    poses = peer.publisher(PoseStamped, topics.mocap_pose("uav"), qos.STATE)
    commands = peer.publisher(Joy, topics.COMMAND, qos.COMMAND)
    offsets = peer.publisher(Vector3Stamped, topics.CORRIDOR_OFFSET, qos.STATE)

    peer.feed(poses, bad_poses(), ["invalid_pose"], fuzz_cases, "velocity_observer pose")
    peer.feed(commands, bad_joys(), ["invalid_command"], fuzz_cases,
              "velocity_observer command")
    peer.feed(offsets, bad_offsets(True), ["invalid_offset"], fuzz_cases,
              "velocity_observer offset")
    # absurd stamps and absurd (finite) positions are not drops: each one is an estimator
    # event (a restart, or a jump rejected by the innovation gate)
    events = ("initialised", "reinitialised_gap", "reset_time_backwards", "out_of_order",
              "duplicate", "updated", "rejected_jump", "reinitialised_jump")
    absurd = stamp_variants(pose) + [pose(x=HUGE, t_s=2.0 + 0.01 * k) for k in range(7)]
    peer.feed(poses, absurd, events, fuzz_cases, "velocity_observer pose")
    assert all(np.isfinite(m.pose.pose.position.z) for m in odometry)

    for k in range(3):  # good poses after all that: odometry comes out, finite
        before = len(odometry)
        poses.publish(pose(z=1.0 + 0.001 * k, t_s=3000.0 + 0.01 * k))
        assert spin_until(lambda b=before: len(odometry) > b, 10.0)
    assert math.isclose(odometry[-1].pose.pose.position.z, 1.002, abs_tol=0.01)
    assert math.isclose(odometry[-1].header.stamp.sec, 3000, abs_tol=1)


# --- position_controller ---------------------------------------------------------------------

def odometry_msg(t_s: float = 1.0, position: tuple = (0.0, 0.0, 1.0),
                 q: tuple = (0.0, 0.0, 0.0, 1.0), velocity: tuple = (0.0, 0.0, 0.0)
                 ) -> Odometry:
    msg = Odometry()
    msg.header.stamp = s_to_stamp(t_s)
    p, o, v = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
    p.x, p.y, p.z = position
    o.x, o.y, o.z, o.w = q
    v.x, v.y, v.z = velocity
    return msg


def test_position_controller_callbacks(ros_context: Any, executor: Any,
                                       spin_until: Callable[..., bool],
                                       fuzz_cases: collections.Counter) -> None:
    from uav_corridor.ros.position_controller import PositionControllerNode

    peer = start(ros_context, executor, spin_until, PositionControllerNode, "position_controller")
    node = peer.node
    commands = peer.listen(Joy, topics.COMMAND, qos.COMMAND)
    odom = peer.publisher(Odometry, topics.ODOMETRY, qos.STATE)
    offsets = peer.publisher(Vector3Stamped, topics.CORRIDOR_OFFSET, qos.STATE)
    goals = peer.publisher(PoseStamped, topics.GOAL, qos.STATE)
    paths = peer.publisher(Path, topics.PATH, qos.STATE)

    bad_odometry = [odometry_msg(q=(0.0, 0.0, 0.0, 0.0)), odometry_msg(q=(1e-6, 0, 0, 0))]
    for value in BAD:
        bad_odometry += [odometry_msg(position=(value, 0.0, 1.0)),
                         odometry_msg(q=(0.0, value, 0.0, 1.0)),
                         odometry_msg(velocity=(0.0, 0.0, value))]
    peer.feed(odom, bad_odometry, ["bad odometry"], fuzz_cases, "position_controller odometry")
    peer.feed(offsets, bad_offsets(False), ["bad corridor_offset"], fuzz_cases,
              "position_controller offset")
    bad_goals = [pose(x=v) for v in BAD] + [pose(z=v) for v in BAD]
    peer.feed(goals, bad_goals, ["bad goal"], fuzz_cases, "position_controller goal")
    nan_path, empty_path = Path(), Path()
    nan_path.poses = [pose(), pose(y=math.nan)]
    huge_path = Path()
    huge_path.poses = [pose(x=math.inf)] * 1000
    peer.feed(paths, [empty_path, nan_path, huge_path], ["bad path"], fuzz_cases,
              "position_controller path")
    assert node.core.state is None  # nothing bad was taken as the state

    # fresh (stamped now): no command goes out before fresh odometry (finding R10)
    odom.publish(odometry_msg(t_s=node.now_s(), position=(0.5, -0.25, 0.75)))
    assert spin_until(lambda: node.core.state is not None, 10.0)
    assert node.core.state.position_m == (0.5, -0.25, 0.75)
    before = len(commands)
    assert spin_until(lambda: len(commands) > before + 5, 10.0)  # still ticking at its rate
    assert all(all(map(math.isfinite, c.axes)) for c in commands)


# --- radio_bridge ----------------------------------------------------------------------------

def test_radio_bridge_command_callback(ros_context: Any, executor: Any,
                                       spin_until: Callable[..., bool], udp_port: int,
                                       fuzz_cases: collections.Counter) -> None:
    from uav_corridor.ros.radio_bridge import RadioBridge

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as vehicle:
        vehicle.bind(("127.0.0.1", udp_port))
        node = RadioBridge(context=ros_context, parameter_overrides=node_parameters(
            "radio_bridge", dsm2_port=udp_port))
        peer = Peer(ros_context, executor, spin_until, node)
        commands = peer.publisher(Joy, topics.COMMAND, qos.COMMAND)
        peer.feed(commands, bad_joys(), ["rejected commands"], fuzz_cases,
                  "radio_bridge command")
        assert node.core.commands_accepted == 0 and node.failsafe
        commands.publish(joy([0.1, -0.1, 0.0, 0.5], [1]))
        assert spin_until(lambda: node.core.commands_accepted == 1 and not node.failsafe, 10.0)


# --- vanishing_point_node --------------------------------------------------------------------

CAMERA = CameraModel.load(config_file("camera.yaml"))


@functools.cache
def corridor_frame() -> np.ndarray:
    """A synthetic corridor view with a known, estimable pose (vision.synthetic)."""
    return render_corridor(CAMERA, y_m=0.3, z_m=-0.2, pitch_rad=0.05, yaw_rad=0.1,
                           noise="low").image


@functools.cache
def rotation_result() -> Any:
    result = CorridorEstimator(CAMERA).estimate_rotation(corridor_frame())
    assert result.ok, result.reason
    return result


def image(encoding: str = "bgr8", width: int = 320, height: int = 240, step: int | None = None,
          data: bytes | None = None) -> Image:
    msg = Image()
    msg.header.stamp = s_to_stamp(1.0)
    msg.encoding, msg.width, msg.height = encoding, width, height
    msg.step = width * 3 if step is None else step
    msg.data = bytes(msg.step * height) if data is None else data
    return msg


def bad_images() -> list[Image]:
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 255, 320 * 240 * 3, dtype=np.uint8).tobytes()
    return [image(encoding=e, data=noise) for e in ("", "bgr16", "8UC3", "mono16", "yuv422",
                                                    "jpeg", "BGR8")] + [
        image(width=0), image(height=0), image(width=0, height=0, data=b""),
        image(step=100), image(data=b""), image(data=noise[:-1]), image(data=noise + b"\0"),
        image(width=2**31, height=1, step=2**31, data=b"\0" * 64),
        image(encoding="mono8", step=320, data=noise[:320 * 240 - 7]),
    ]


def camera_info(**fields: Any) -> CameraInfo:
    msg = model_to_camera_info(CAMERA, s_to_stamp(1.0), "camera_optical_frame")
    for key, value in fields.items():
        setattr(msg, key, value)
    return msg


def bad_camera_infos() -> list[CameraInfo]:
    k = list(CAMERA.K.ravel())
    out = [camera_info(k=[0.0] * 9), camera_info(width=0), camera_info(height=0)]
    for value in BAD:
        out += [camera_info(k=[value, *k[1:]]), camera_info(d=[value] * 5)]
    out += [camera_info(k=[-200.0, *k[1:]]), camera_info(distortion_model="fisheye99")]
    return out


def test_vanishing_point_node_callbacks(ros_context: Any, executor: Any,
                                        spin_until: Callable[..., bool],
                                        fuzz_cases: collections.Counter) -> None:
    from uav_corridor.ros.vanishing_point_node import VanishingPointNode

    peer = start(ros_context, executor, spin_until,
                 VanishingPointNode, "vanishing_point_node", camera_info_wait_s=0.0,
                 debug_image_rate_hz=0.0)
    segments = peer.listen(PointCloud2, topics.SEGMENTS, qos.STATE)
    images = peer.publisher(Image, topics.CAMERA_IMAGE, qos.SENSOR_DATA)
    infos = peer.publisher(CameraInfo, topics.CAMERA_INFO, qos.SENSOR_DATA)

    peer.feed(infos, bad_camera_infos(), ["bad camera_info"], fuzz_cases,
              "vanishing_point_node camera_info")
    peer.feed(images, bad_images(), ["bad input"], fuzz_cases, "vanishing_point_node image")
    # odd but well-formed images (tiny, flat, noise, absurd stamps) are processed or fail
    # with a counted reason, never crash
    rng = np.random.default_rng(1)
    odd = [array_to_image(np.zeros((1, 1, 3), np.uint8), "bgr8", s_to_stamp(2.0), "c"),
           array_to_image(np.zeros((2, 3), np.uint8), "mono8", s_to_stamp(2.0), "c"),
           array_to_image(np.full((240, 320, 3), 255, np.uint8), "bgr8", s_to_stamp(2.0), "c"),
           array_to_image(rng.integers(0, 255, (240, 320, 3), dtype=np.uint8), "bgr8",
                          s_to_stamp(2.0), "c")]
    odd += stamp_variants(lambda: array_to_image(corridor_image(0), "bgr8", s_to_stamp(0.0),
                                                 "c"))
    peer.feed(images, odd, ["processed", "failed", "bad input", "internal errors"], fuzz_cases,
              "vanishing_point_node image")
    assert peer.counter("internal errors") == 0

    infos.publish(camera_info())
    before = len(segments)
    images.publish(array_to_image(corridor_frame(), "bgr8", s_to_stamp(5.0), "c"))
    assert spin_until(lambda: len(segments) > before, 20.0)
    assert len(cloud_to_segments(segments[-1])) > 10


# --- corridor_pose_node ----------------------------------------------------------------------

def vision_inputs(t_s: float) -> tuple[PointCloud2, PointStamped, QuaternionStamped]:
    """The three inputs of a real frame, as vanishing_point_node would publish them."""
    result = rotation_result()
    header = PointStamped().header
    header.stamp = s_to_stamp(t_s)
    return (segments_to_cloud(result.segment_set, header),
            vanishing_point_to_point(result.vanishing_point, header),
            rotation_to_quaternion(result.rotation, header))


def bad_triplets(t0_s: float) -> list[tuple[Any, Any, Any]]:
    out = []
    for k in range(17):
        segs, vp, rot = vision_inputs(t0_s + 0.1 * k)
        data = bytearray(segs.data)
        if k == 0:
            segs.fields = segs.fields[::-1]
        elif k == 1:
            segs.data = bytes(data[:-1])
        elif k == 2:
            segs.point_step = 32
        elif k == 3:
            data[0:8] = struct.pack("<d", math.nan)
            segs.data = bytes(data)
        elif k == 4:
            data[32] = 9  # label 9 is no SegmentClass
            segs.data = bytes(data)
        elif k in (5, 6, 7):
            vp.point.x = BAD[k - 5]
        elif k in (8, 9, 10):
            rot.quaternion.w = BAD[k - 8]
        elif k == 11:
            rot.quaternion.x = rot.quaternion.y = rot.quaternion.z = rot.quaternion.w = 0.0
        elif k == 12:
            rot.quaternion.w *= 3.0
        elif k == 13:
            data[8:16] = struct.pack("<d", math.inf)
            segs.data = bytes(data)
        elif k == 14:
            vp.point.y = -math.inf
        elif k == 15:
            segs.is_bigendian = True
        else:
            segs = PointCloud2(header=segs.header)  # no fields at all
        out.append((segs, vp, rot))
    return out


def test_corridor_pose_node_callbacks(ros_context: Any, executor: Any,
                                      spin_until: Callable[..., bool],
                                      fuzz_cases: collections.Counter) -> None:
    from uav_corridor.ros.corridor_pose_node import CorridorPoseNode

    peer = start(ros_context, executor, spin_until, CorridorPoseNode, "corridor_pose_node")
    offsets = peer.listen(Vector3Stamped, topics.CORRIDOR_OFFSET, qos.STATE)
    pubs = (peer.publisher(PointCloud2, topics.SEGMENTS, qos.STATE),
            peer.publisher(PointStamped, topics.VANISHING_POINT, qos.STATE),
            peer.publisher(QuaternionStamped, topics.ROTATION, qos.STATE))
    infos = peer.publisher(CameraInfo, topics.CAMERA_INFO, qos.SENSOR_DATA)

    peer.feed(infos, bad_camera_infos(), ["bad camera_info"], fuzz_cases,
              "corridor_pose_node camera_info")
    cases = 0
    for triplet in bad_triplets(10.0):
        before = peer.counter("bad input")
        for pub, msg in zip(pubs, triplet, strict=True):
            pub.publish(msg)
        assert spin_until(lambda b=before: peer.counter("bad input") > b, 10.0), triplet
        cases += 1
    fuzz_cases["corridor_pose_node inputs (node callback)"] += cases * 3
    # absurd stamps: paired (time jumps restart the pairing), processed, never a crash
    for sec, nanosec in ABSURD_STAMPS:
        before = peer.counter("paired")
        for pub, msg in zip(pubs, vision_inputs(0.0), strict=True):
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            pub.publish(msg)
        assert spin_until(lambda b=before: peer.counter("paired") > b, 10.0)
    fuzz_cases["corridor_pose_node inputs (node callback)"] += 3 * len(ABSURD_STAMPS)
    assert peer.counter("internal errors") == 0

    infos.publish(camera_info())
    before = len(offsets)
    for pub, msg in zip(pubs, vision_inputs(20.0), strict=True):
        pub.publish(msg)
    assert spin_until(lambda: len(offsets) > before, 10.0)
    assert np.isfinite([offsets[-1].vector.y, offsets[-1].vector.z]).all()


# --- mocap_bridge (its input is the Vicon UDP socket) ------------------------------------------

def test_mocap_bridge_datagrams(ros_context: Any, executor: Any,
                                spin_until: Callable[..., bool], udp_port: int,
                                fuzz_cases: collections.Counter) -> None:
    import random

    from uav_corridor.protocols import vicon
    from uav_corridor.ros.mocap_bridge import MocapBridge

    peer = start(ros_context, executor, spin_until, MocapBridge, "mocap_bridge", port=udp_port)
    node = peer.node
    received = peer.listen(PoseStamped, topics.mocap_pose("uav"), qos.MOCAP)
    good = vicon.encode(vicon.ViconPacket(
        7, (vicon.ViconObject("uav", (1000.0, 2000.0, 500.0), (0.0, 0.0, 0.1)),)), pad_to=1024)
    rng = random.Random(7)
    bad = [b"", b"\0", good[:-1] + b"\x01", good[:20], good + b"\x01" * 60000]
    while len(bad) < 150:
        candidate = mutate_bytes(good, rng, max_len=2048)
        try:
            vicon.decode(candidate)
        except vicon.ViconPacketError:
            bad.append(candidate)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        sender.bind(("127.0.0.1", 0))
        for n, data in enumerate(bad, start=1):  # one at a time: UDP may drop a burst
            sender.sendto(data, ("127.0.0.1", node.port))
            assert spin_until(lambda n=n: node.stream.counters["malformed"] == n, 10.0), \
                (node.stream.counters, data[:40])
        assert node.diagnostics.health.counters["errors"] == 0 and not received
        sender.sendto(good, ("127.0.0.1", node.port))
        assert spin_until(lambda: len(received) == 1, 10.0)
    fuzz_cases["mocap_bridge datagram (node callback)"] += len(bad)
    assert math.isclose(received[0].pose.position.y, 2.0)


def test_camera_info_with_an_unusable_distortion_vector_is_refused(
        ros_context: Any, executor: Any, spin_until: Callable[..., bool]) -> None:
    from uav_corridor.ros.vanishing_point_node import VanishingPointNode

    peer = start(ros_context, executor, spin_until,
                 VanishingPointNode, "vanishing_point_node", camera_info_wait_s=0.0,
                 debug_image_rate_hz=0.0)
    node = peer.node
    images = peer.publisher(Image, topics.CAMERA_IMAGE, qos.SENSOR_DATA)
    infos = peer.publisher(CameraInfo, topics.CAMERA_INFO, qos.SENSOR_DATA)
    # (F5: once accepted, every later image failed inside the estimator)
    infos.publish(camera_info(d=[0.01, 0.0, 0.0]))
    assert spin_until(lambda: peer.counter("bad camera_info") == 1, 10.0)
    assert node.tracker.source == "parameters"
    images.publish(array_to_image(corridor_frame(), "bgr8", s_to_stamp(5.0), "c"))
    assert spin_until(lambda: peer.counter("received") == 1, 10.0)
    assert spin_until(lambda: peer.counter("processed") == 1, 10.0)
    assert peer.counter("internal errors") == 0
