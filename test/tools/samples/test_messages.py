"""The sample bag bags/corridor_flight.mcap replayed into the vision and estimation, compared
with the ground truth recorded in it."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from scipy.spatial.transform import Rotation

from uav_corridor.bag.reader import BagReader, read_messages
from uav_corridor.ros import qos, topics
from uav_corridor.ros.bag_player import BagPlayer
from uav_corridor.ros.conversions.image import camera_info_to_model, image_to_array
from uav_corridor.ros.testing import node_parameters
from uav_corridor.sim.config import SimConfig
from uav_corridor.util.paths import bags_dir

SAMPLE = bags_dir() / "corridor_flight.mcap"
GEOMETRY = SimConfig().corridor.geometry()
CAMERA_OFFSET_M = np.array(SimConfig().camera.offset_m)

pytestmark = pytest.mark.skipif(not SAMPLE.exists(), reason=f"{SAMPLE} not generated "
                                "(python -m uav_corridor.tools.samples.sample_flight)")


class Truth:
    """Ground truth of the flight, looked up by stamp (latest sample at or before it)."""

    def __init__(self, path: Path) -> None:
        samples = [(t, m) for _, m, t in read_messages(path, topics=["/sim/ground_truth"])]
        self.t_ns = np.array([t for t, _ in samples])
        self.odometry = [m for _, m in samples]

    def at(self, t_ns: int) -> Odometry:
        return self.odometry[int(np.searchsorted(self.t_ns, t_ns, side="right")) - 1]

    def offsets(self, t_ns: int) -> tuple[float, float, float]:
        """(x in the corridor, y_r, z_r) of the camera at t."""
        pose = self.at(t_ns).pose.pose
        q = pose.orientation
        body = Rotation.from_quat([q.x, q.y, q.z, q.w])
        camera = np.array([pose.position.x, pose.position.y, pose.position.z]) + body.apply(
            CAMERA_OFFSET_M)
        x, y, z = GEOMETRY.to_corridor(camera)
        return x, y / GEOMETRY.half_width_m, z / GEOMETRY.half_height_m


def test_sample_bag_is_complete_and_holds_the_flight() -> None:
    summary = BagReader(SAMPLE).summary()
    assert not summary.problems
    counts = {t.name: t.message_count for t in summary.topics}
    for topic in ("/camera/image_raw", "/camera/camera_info", "/mocap/uav/pose",
                  "/sim/ground_truth", "/state/odometry", "/cmd/attitude_thrust",
                  "/controller/phase"):
        assert counts.get(topic, 0) > 0, topic
    truth = Truth(SAMPLE)
    xs = [truth.offsets(t)[0] for t in truth.t_ns]
    assert min(xs) < 0 < 4.0 < max(xs)  # from the room deep into the corridor
    assert summary.size_bytes < 5_000_000


def test_vision_offline_over_the_sample_images_matches_the_ground_truth() -> None:
    """In-process replay without DDS (read_messages) through the vision library."""
    from uav_corridor.vision import CorridorEstimator

    truth = Truth(SAMPLE)
    _, info, _ = next(read_messages(SAMPLE, topics=["/camera/camera_info"]))
    estimator = CorridorEstimator(camera_info_to_model(info))
    errors = []
    for _, msg, t_ns in read_messages(SAMPLE, topics=["/camera/image_raw"]):
        x, y_r, z_r = truth.offsets(t_ns)
        result = estimator.estimate(image_to_array(msg))
        if x > 0.5 and result.ok:
            errors.append((result.lateral - y_r, result.vertical - z_r))
    errors_arr = np.abs(np.array(errors))
    print(f"offline vision over {len(errors_arr)} corridor frames: median |y_r error| "
          f"{np.median(errors_arr[:, 0]):.4f}, |z_r error| {np.median(errors_arr[:, 1]):.4f}")
    assert len(errors_arr) >= 50
    assert np.median(errors_arr[:, 0]) < 0.05 and np.median(errors_arr[:, 1]) < 0.08


@pytest.mark.slow
def test_replay_into_the_vision_and_estimation_nodes(executor: Any, spin_until: Any) -> None:
    from uav_corridor.ros.corridor_pose_node import CorridorPoseNode
    from uav_corridor.ros.vanishing_point_node import VanishingPointNode
    from uav_corridor.ros.velocity_observer import VelocityObserver

    sim_time = Parameter("use_sim_time", value=True)
    consumers = [
        VanishingPointNode(context=executor.context, parameter_overrides=[
            *node_parameters("vanishing_point_node", debug_image_rate_hz=0.0), sim_time]),
        CorridorPoseNode(context=executor.context, parameter_overrides=[
            *node_parameters("corridor_pose_node"), sim_time]),
        VelocityObserver(context=executor.context, parameter_overrides=[
            *node_parameters("velocity_observer"), sim_time]),
    ]
    probe = Node("sample_probe", context=executor.context)
    got: dict[str, list[Any]] = defaultdict(list)
    probe.create_subscription(Vector3Stamped, topics.CORRIDOR_OFFSET,
                              got["offset"].append, qos.STATE)
    probe.create_subscription(Odometry, topics.ODOMETRY, got["odometry"].append, qos.STATE)
    for node in [*consumers, probe]:
        executor.add_node(node)
    player = BagPlayer(context=executor.context, parameter_overrides=node_parameters(
        "bag_player", bag_path=str(SAMPLE), delay_s=2.0, exit_when_done=False, rate=1.0,
        topics=["/camera/image_raw", "/camera/camera_info", "/mocap/uav/pose",
                "/cmd/attitude_thrust"]))
    executor.add_node(player)
    assert spin_until(player.finished.is_set, 120)
    spin_until(lambda: False, 1.0)
    assert player.completed and not player.problems

    truth = Truth(SAMPLE)
    stamp = lambda m: m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec  # noqa: E731
    vision = [(m.vector.y - truth.offsets(stamp(m))[1], m.vector.z - truth.offsets(stamp(m))[2])
              for m in got["offset"] if truth.offsets(stamp(m))[0] > 0.5]
    assert len(vision) >= 30, f"only {len(vision)} corridor offsets inside the corridor"
    vision_err = np.median(np.abs(np.array(vision)), axis=0)
    print(f"replayed vision nodes: {len(vision)} offsets, median |y_r error| "
          f"{vision_err[0]:.4f}, |z_r error| {vision_err[1]:.4f}")
    assert vision_err[0] < 0.05 and vision_err[1] < 0.08

    def velocity_world(m: Odometry) -> np.ndarray:
        q = m.pose.pose.orientation
        v = m.twist.twist.linear
        return Rotation.from_quat([q.x, q.y, q.z, q.w]).apply([v.x, v.y, v.z])

    speed_err = [np.linalg.norm(velocity_world(m) - velocity_world(truth.at(stamp(m))))
                 for m in got["odometry"]]
    assert len(speed_err) > 500
    print(f"replayed velocity_observer: {len(speed_err)} odometry, median |v error| "
          f"{np.median(speed_err):.3f} m/s, p90 {np.percentile(speed_err, 90):.3f} m/s")
    assert float(np.median(speed_err)) < 0.1  # m/s, along a flight at up to ~1 m/s


def test_every_channel_decodes_as_foxglove_does_and_the_camera_mount_is_in_tf_static() -> None:
    """Foxglove parses ros2msg schemas and CDR itself (mcap-ros2-support is its Python
    counterpart): every channel of the sample decodes, /tf_static included, and that
    holds base_link -> camera_optical_frame exactly as the sim renders the camera."""
    from collections import Counter

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from uav_corridor.ros.static_frames import camera_mount

    counts: Counter[str] = Counter()
    transforms = []
    with SAMPLE.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            if channel.topic == "/tf_static":
                transforms += decoded.transforms
    summary = BagReader(SAMPLE).summary()
    assert counts == {t.name: t.message_count for t in summary.topics}
    (mount,) = transforms
    expected = camera_mount(SimConfig().camera.offset_m, SimConfig().camera.tilt_rad)
    assert (mount.header.frame_id, mount.child_frame_id) == ("base_link", "camera_optical_frame")
    t, q = mount.transform.translation, mount.transform.rotation
    assert (t.x, t.y, t.z) == pytest.approx(expected.translation_m)
    assert (q.x, q.y, q.z, q.w) == pytest.approx(expected.rotation_xyzw)
