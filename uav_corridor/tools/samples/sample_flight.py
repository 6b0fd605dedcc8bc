"""Regenerate the sample bag `bags/corridor_flight.mcap`: a flight into the corridor in the sim.

    python -m uav_corridor.tools.samples.sample_flight [--output bags/corridor_flight.mcap]

1. Fly: one process runs the closed loop on sim time (sim_node, mocap_bridge,
   velocity_observer, position_controller, radio_bridge over DSM2) and bag_recorder. The
   vehicle takes off in the MOCA room, hovers, then follows waypoints through the corridor
   entrance and down the corridor (mocap-based position control, so the recording does not
   depend on the vision). Recorded from the start of the waypoint phase: mocap poses, ground
   truth, odometry, commands, the controller phase and the recorder's /tf_static (the
   camera mount); log times are sim time.
2. Camera: the onboard camera is rendered afterwards from the recorded ground truth, at
   `--image-hz` of sim time, with the sim's own renderer, world and camera mount
   (`sim.camera.Renderer`, the default `SimConfig`), and merged into the bag as
   `/camera/image_raw` + `/camera/camera_info` (what camera_node publishes in the lab).
   Rendering in the loop (`camera.publish_images`) costs ~30 ms of CPU per frame, which
   on a loaded 2-core machine starves the 200 Hz controller; rendering afterwards gives the
   same images, every frame, repeatably.
"""

from __future__ import annotations

import argparse
import heapq
import math
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from uav_corridor.util.paths import bags_dir

RECORDED = ("/mocap/uav/pose", "/sim/ground_truth", "/state/odometry", "/cmd/attitude_thrust",
            "/controller/phase")
IMAGE_TOPIC, INFO_TOPIC = "/camera/image_raw", "/camera/camera_info"
CAMERA_FRAME = "camera_optical_frame"
#: Waypoints (world, m): out of the room through the corridor entrance (x = 4) and along
#: the corridor's centre line, with a lateral and a vertical excursion for the vision.
WAYPOINTS = ((2.5, 0.0, 1.25), (5.0, 0.3, 1.25), (7.0, -0.3, 1.1), (9.0, 0.0, 1.35))


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", type=Path, default=bags_dir() / "corridor_flight.mcap")
    parser.add_argument("--image-hz", type=float, default=10.0, help="camera rate [Hz]")
    parser.add_argument("--real-time-factor", type=float, default=0.5,
                        help="sim pacing (lower on a loaded machine; the bag is in sim time)")
    parser.add_argument("--timeout-s", type=float, default=600.0, help="wall-time limit")
    return parser.parse_args(argv)


def _params(name: str, **values: Any) -> list[Any]:
    """A node's YAML parameters with overrides, on sim time."""
    from rclpy.parameter import Parameter

    from uav_corridor.ros.testing import node_parameters

    return [*node_parameters(name, **values), Parameter("use_sim_time", value=True)]


def _loop(context: Any, args: argparse.Namespace) -> list[Any]:
    """The closed loop's nodes: sim, mocap bridge, observer, controller, radio bridge."""
    from uav_corridor.ros.mocap_bridge import MocapBridge
    from uav_corridor.ros.position_controller import PositionControllerNode
    from uav_corridor.ros.radio_bridge import RadioBridge
    from uav_corridor.ros.sim_node import SimNode
    from uav_corridor.ros.velocity_observer import VelocityObserver
    from uav_corridor.util.net import free_tcp_port, free_udp_port

    vicon, dsm2 = free_udp_port(), free_udp_port()
    return [
        SimNode(context=context, parameter_overrides=_params(
            "sim_node", real_time_factor=args.real_time_factor, vicon__port=vicon,
            radio__dsm2_port=dsm2, radio__mavlink_port=0, camera__enabled=False,
            camera__video_port=free_tcp_port())),
        MocapBridge(context=context, parameter_overrides=_params("mocap_bridge", port=vicon)),
        VelocityObserver(context=context, parameter_overrides=_params("velocity_observer")),
        PositionControllerNode(context=context, parameter_overrides=_params(
            "position_controller")),
        RadioBridge(context=context, parameter_overrides=_params(
            "radio_bridge", protocol="dsm2", dsm2_port=dsm2)),
    ]


class _Flight:
    """The closed loop, a ground-truth probe and the services to fly it."""

    def __init__(self, args: argparse.Namespace) -> None:
        import rclpy
        from nav_msgs.msg import Odometry
        from nav_msgs.msg import Path as PathMsg
        from rclpy.context import Context
        from rclpy.executors import MultiThreadedExecutor
        from rclpy.node import Node
        from rclpy.parameter import Parameter

        from uav_corridor.ros import qos, topics

        self.context = Context()
        rclpy.init(context=self.context)
        self.nodes = _loop(self.context, args)
        self.controller = self.nodes[3]
        self.probe = Node("sample_flight", context=self.context,
                          parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.position: list[tuple[float, float, float]] = []
        self.probe.create_subscription(Odometry, topics.SIM_GROUND_TRUTH, lambda m: self.position
                                       .append((m.pose.pose.position.x, m.pose.pose.position.y,
                                                m.pose.pose.position.z)), qos.STATE)
        self.path_pub = self.probe.create_publisher(PathMsg, topics.PATH, qos.STATE)
        self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
        for node in [*self.nodes, self.probe]:
            self.executor.add_node(node)

    def add(self, node: Any) -> None:
        self.nodes.insert(0, node)
        self.executor.add_node(node)

    def spin_until(self, predicate: Any, timeout_s: float, what: str) -> None:
        from uav_corridor.ros.testing import spin_until

        if not spin_until(self.executor, predicate, timeout_s):
            raise RuntimeError(what)

    def phase(self) -> str:
        return str(self.controller.core.phase.value)

    def call(self, srv: Any, name: str, request: Any) -> None:
        client = self.probe.create_client(srv, name)
        if not client.wait_for_service(timeout_sec=20.0):
            raise RuntimeError(f"no service {name}")
        future = client.call_async(request)
        self.spin_until(future.done, 30.0, f"{name} did not answer")
        if not future.result().success:
            raise RuntimeError(f"{name} failed: {future.result().message}")

    def fly_path(self, waypoints: tuple[tuple[float, float, float], ...]) -> None:
        from nav_msgs.msg import Path as PathMsg

        from uav_corridor.tools.samples.messages import pose_message

        path = PathMsg()
        path.header.frame_id = "world"
        path.poses = [pose_message(0, 0) for _ in waypoints]
        for pose, (x, y, z) in zip(path.poses, waypoints, strict=True):
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, z
        self.path_pub.publish(path)

    def close(self) -> None:
        import rclpy

        for node in [*self.nodes, self.probe]:
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


def fly(args: argparse.Namespace, raw_bag: Path) -> None:
    """Step 1: take off, hover, fly the waypoints while bag_recorder records RECORDED."""
    from std_srvs.srv import SetBool, Trigger

    from uav_corridor.ros import topics
    from uav_corridor.ros.bag_recorder import BagRecorder

    flight = _Flight(args)
    ctrl = flight.controller
    try:
        flight.spin_until(lambda: ctrl.core.odometry_fresh(ctrl.now_s()), 60.0,
                          "no odometry from the sim")
        flight.call(SetBool, topics.SRV_ARM, SetBool.Request(data=True))
        flight.call(Trigger, topics.SRV_TAKEOFF, Trigger.Request())
        flight.spin_until(lambda: flight.phase() == "hover", args.timeout_s,
                          "takeoff did not end in hover")
        recorder = BagRecorder(context=flight.context, parameter_overrides=_params(
            "bag_recorder", output=str(raw_bag), topics=list(RECORDED),
            discovery_period_s=0.1))
        flight.add(recorder)
        flight.spin_until(lambda: set(RECORDED) <= set(recorder.recorder.topics), 10.0,
                          "the recorder did not find every topic")
        flight.fly_path(WAYPOINTS)
        flight.spin_until(lambda: flight.phase() == "waypoints", 20.0,
                          "the controller did not take the path")
        flight.spin_until(lambda: flight.phase() == "hover", args.timeout_s,
                          "the path was not completed")
        miss_m = math.dist(flight.position[-1], WAYPOINTS[-1])
        if miss_m > 0.3:
            raise RuntimeError(f"the flight ended {miss_m:.2f} m from the last waypoint (at "
                               f"{tuple(round(v, 2) for v in flight.position[-1])})")
    finally:
        flight.close()


def _frames(truth: list[tuple[int, Any]], image_hz: float) -> Iterator[tuple[int, Any]]:
    """(sim time ns, ground-truth Odometry) of each camera frame: the latest truth sample at
    or before each multiple of 1/image_hz."""
    period_ns = round(1e9 / image_hz)
    t_ns, index = truth[0][0], 0
    while t_ns <= truth[-1][0]:
        while index + 1 < len(truth) and truth[index + 1][0] <= t_ns:
            index += 1
        yield t_ns, truth[index][1]
        t_ns += period_ns


def add_camera(raw_bag: Path, output: Path, image_hz: float) -> int:
    """Step 2: render the onboard camera along the recorded ground truth and merge it in."""
    from rclpy.serialization import serialize_message

    from uav_corridor.bag.metadata import RECORDED_BY
    from uav_corridor.bag.reader import BagReader
    from uav_corridor.bag.writer import BagWriter
    from uav_corridor.ros import qos
    from uav_corridor.ros.bag_qos import profiles_to_yaml
    from uav_corridor.ros.conversions.image import array_to_image, model_to_camera_info
    from uav_corridor.sim.camera import CameraMount, Renderer, load_camera_model
    from uav_corridor.sim.config import SimConfig
    from uav_corridor.sim.world import build_world_spec
    from uav_corridor.tools.samples.messages import stamp

    config = SimConfig()
    model = load_camera_model(config.camera.camera_info_url, config.camera.hfov_rad)
    mount = CameraMount(tuple(config.camera.offset_m), config.camera.tilt_rad)
    renderer = Renderer(build_world_spec(config.corridor.geometry(), config.room, config.decor),
                        model, config.camera.near_m, config.camera.far_m)
    reader = BagReader(raw_bag)
    summary = reader.summary()  # the recording's gap/drop figures go on into the sample
    custom = {k: v for k, v in summary.custom_data.items() if k != RECORDED_BY}
    truth = [(t, m) for topic, m, t in reader.read(["/sim/ground_truth"])]
    if not truth:
        raise RuntimeError(f"no ground truth in {raw_bag}")

    def camera_messages() -> Iterator[tuple[int, str, bytes, int]]:
        for t_ns, odom in _frames(truth, image_hz):
            p, q = odom.pose.pose.position, odom.pose.pose.orientation
            image = renderer.render(mount, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
            info = model_to_camera_info(model, stamp(t_ns), CAMERA_FRAME)
            yield t_ns, INFO_TOPIC, serialize_message(info), t_ns
            msg = array_to_image(image, "bgr8", stamp(t_ns), CAMERA_FRAME)
            yield t_ns, IMAGE_TOPIC, serialize_message(msg), t_ns

    recorded = ((raw.log_time_ns, raw.topic, raw.data, raw.publish_time_ns)
                for raw in reader.messages())
    frames = 0
    try:
        with BagWriter(output, custom_data=lambda: custom) as writer:
            for topic in summary.topics:
                writer.add_topic(topic.name, topic.type_name, topic.offered_qos_profiles)
            sensor_qos = profiles_to_yaml([qos.SENSOR_DATA])
            writer.add_topic(IMAGE_TOPIC, "sensor_msgs/msg/Image", sensor_qos)
            writer.add_topic(INFO_TOPIC, "sensor_msgs/msg/CameraInfo", sensor_qos)
            for log_ns, topic, data, publish_ns in heapq.merge(recorded, camera_messages()):
                writer.write(topic, data, log_ns, publish_ns)
                frames += topic == IMAGE_TOPIC
    finally:
        renderer.close()
    return frames


def main(argv: list[str] | None = None) -> int:
    args = _arguments(argv)
    if args.output.exists():
        print(f"sample_flight: error: {args.output} exists (delete it to regenerate)",
              file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="sample_flight_") as tmp:
        raw = Path(tmp) / "flight.mcap"
        try:
            fly(args, raw)
            frames = add_camera(raw, args.output, args.image_hz)
        except RuntimeError as exc:
            print(f"sample_flight: error: {exc}", file=sys.stderr)
            return 1
    print(f"wrote {args.output}: {frames} camera frames, "
          f"{args.output.stat().st_size / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
