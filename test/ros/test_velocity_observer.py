"""velocity_observer spun in-process with pose, command and vision streams, compared with
the truth; bad input counted; the node as its own process refuses bad parameters."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Joy

from uav_corridor.common.measurements import PoseMeasurement
from uav_corridor.estimation import trajectories as tr
from uav_corridor.estimation.evaluate import velocity_rms
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.command import command_to_joy
from uav_corridor.ros.conversions.odometry import odometry_to_estimate
from uav_corridor.ros.conversions.pose import measurement_to_pose
from uav_corridor.ros.conversions.stamps import s_to_stamp, stamp_to_s
from uav_corridor.ros.testing import node_parameters
from uav_corridor.ros.velocity_observer import VelocityObserver

T0 = 1000.0  # stamps start here (sim time)
A_MAX = 19.6


class Harness:
    """The observer plus a probe node that feeds it and collects what it publishes."""

    def __init__(self, ros_context: Any, executor: Any, spin_until: Callable[..., bool],
                 use_sim_time: bool = False, **overrides: Any) -> None:
        import rclpy
        from rclpy.parameter import Parameter

        params = node_parameters("velocity_observer", **overrides)
        params.append(Parameter("use_sim_time", value=use_sim_time))
        self.node = VelocityObserver(context=ros_context, parameter_overrides=params)
        self.probe = rclpy.create_node("probe", context=ros_context)
        for n in (self.node, self.probe):
            executor.add_node(n)
        self.spin_until = spin_until
        self.odometry: list[Odometry] = []
        self.fd: list[TwistStamped] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.probe.create_subscription(Odometry, topics.ODOMETRY, self.odometry.append,
                                       qos.STATE)
        self.probe.create_subscription(TwistStamped, topics.VELOCITY_FD, self.fd.append,
                                       qos.STATE)
        self.probe.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                       self.diagnostics.append, qos.DIAGNOSTICS)
        self.poses = self.probe.create_publisher(PoseStamped, topics.mocap_pose("uav"),
                                                 qos.MOCAP)
        self.commands = self.probe.create_publisher(Joy, topics.COMMAND, qos.COMMAND)
        self.offsets = self.probe.create_publisher(Vector3Stamped, topics.CORRIDOR_OFFSET,
                                                   qos.STATE)
        self.clock = self.probe.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        assert spin_until(lambda: self.poses.get_subscription_count() > 0, 10.0)

    def counter(self, key: str) -> int:
        return self.node.diagnostics.health.counters[key]

    def feed_pose(self, m: PoseMeasurement, expect: str = "updated") -> None:
        """Publish one pose and wait until the node has handled it (lockstep: MOCAP QoS
        keeps only the newest sample)."""
        before = self.counter(expect)
        self.poses.publish(measurement_to_pose(m, "world"))
        assert self.spin_until(lambda: self.counter(expect) > before, 5.0), expect

    def set_time(self, t_s: float) -> None:
        self.clock.publish(Clock(clock=s_to_stamp(t_s)))
        assert self.spin_until(
            lambda: abs(self.node.get_clock().now().nanoseconds * 1e-9 - t_s) < 1e-6, 5.0)

    def feed_command(self, cmd: Any) -> None:
        before = self.counter("command")
        self.commands.publish(command_to_joy(cmd))
        assert self.spin_until(lambda: self.counter("command") > before, 5.0)

    def velocity_rms(self, truth: tr.Truth, skip_s: float = 1.0) -> float:
        estimates = [odometry_to_estimate(m) for m in self.odometry]
        t = np.array([e.stamp_s for e in estimates])
        v = np.array([e.velocity_m_s for e in estimates])
        return velocity_rms(t, v, truth.t_s, truth.velocity_m_s, skip_s=skip_s)


def reference(duration_s: float, seed: int = 5) -> tuple[list[PoseMeasurement], tr.Truth]:
    rng = np.random.default_rng(seed)
    t = tr.sample_times(duration_s, rng=rng, start_s=T0)
    poses = tr.measurements(tr.sinusoid_truth(t), noise_m=0.001, rng=rng)
    return poses, tr.sinusoid_truth(np.arange(T0, T0 + duration_s + 0.1, 0.001))


@pytest.fixture
def harness(ros_context: Any, executor: Any, spin_until: Callable[..., bool]
            ) -> Callable[..., Harness]:
    """The observer; without drop-out predictions unless asked (these tests feed poses
    stamped on their own clock, at their own pace)."""
    return lambda **overrides: Harness(ros_context, executor, spin_until,
                                       **({"predict_after_s": 0.0} | overrides))


@pytest.mark.parametrize("method", ["kalman", "observer"])
def test_pose_stream_gives_odometry_that_matches_the_truth(
        harness: Callable[..., Harness], method: str) -> None:
    h = harness(method=method, publish_velocity_fd=True)
    poses, truth = reference(6.0)
    for m in poses:
        h.feed_pose(m, "initialised" if m is poses[0] else "updated")
    assert h.spin_until(lambda: len(h.odometry) == len(poses) and len(h.fd) == len(poses) - 1)
    # one odometry per pose, stamped with it, world -> base_link, velocity rotated back
    assert [stamp_to_s(o.header.stamp) for o in h.odometry] == pytest.approx(
        [m.stamp_s for m in poses], abs=1e-9)
    assert {(o.header.frame_id, o.child_frame_id) for o in h.odometry} == {("world", "base_link")}
    rms = h.velocity_rms(truth)
    assert rms <= (0.03 if method == "kalman" else 0.035)
    fd_t = np.array([stamp_to_s(m.header.stamp) for m in h.fd])
    fd_v = np.array([[m.twist.linear.x, m.twist.linear.y, m.twist.linear.z] for m in h.fd])
    assert velocity_rms(fd_t, fd_v, truth.t_s, truth.velocity_m_s) > 5 * rms
    cov = np.array(h.odometry[-1].twist.covariance).reshape(6, 6)
    assert 0 < cov[0, 0] < 0.01


def test_command_input_on_sim_time_improves_the_estimate(harness: Callable[..., Harness]
                                                         ) -> None:
    h = harness(use_sim_time=True, command__max_thrust_accel_m_s2=A_MAX)
    poses, truth = reference(5.0, seed=6)
    commands = tr.synthetic_commands(5.0, A_MAX, rng=np.random.default_rng(8), start_s=T0)
    ci = 0
    for m in poses:
        while ci < len(commands) and commands[ci].stamp_s <= m.stamp_s:
            h.set_time(commands[ci].stamp_s)
            h.feed_command(commands[ci])
            ci += 1
        h.set_time(m.stamp_s)
        h.feed_pose(m, "initialised" if m is poses[0] else "updated")
    assert h.node.core.input_active
    assert h.velocity_rms(truth) <= 0.015


def test_bad_input_is_counted_and_the_stream_carries_on(harness: Callable[..., Harness]
                                                        ) -> None:
    h = harness()
    poses, _ = reference(1.0)
    for m in poses[:50]:
        h.feed_pose(m, "initialised" if m is poses[0] else "updated")
    bad = measurement_to_pose(poses[50], "world")
    bad.pose.position.x = float("nan")
    h.poses.publish(bad)
    assert h.spin_until(lambda: h.counter("invalid_pose") == 1)
    bad_joy = Joy(axes=[0.0, 0.0], buttons=[1])
    h.commands.publish(bad_joy)
    assert h.spin_until(lambda: h.counter("invalid_command") == 1)
    # a bag loop: time goes back by 0.4 s -> reset, then the stream goes on
    h.feed_pose(PoseMeasurement(poses[10].stamp_s, poses[10].position_m,
                                poses[10].orientation_xyzw), "reset_time_backwards")
    count = len(h.odometry)
    for m in poses[11:20]:
        h.feed_pose(m)
    assert h.spin_until(lambda: len(h.odometry) >= count + 9)
    # the poses stopped: /diagnostics reports the stream stale, with the counts
    assert h.spin_until(lambda: any(s.name == "velocity_observer" and s.level == b"\x03"
                                    and s.message.startswith("no pose for")
                                    and {"invalid_pose count", "invalid_command count",
                                         "reset_time_backwards count"}
                                    <= {kv.key for kv in s.values}
                                    for d in h.diagnostics for s in d.status), 5.0)


def test_vision_offsets_keep_the_estimate_going_when_mocap_is_lost(
        harness: Callable[..., Harness]) -> None:
    h = harness(vision__enabled=True)
    here = np.array([8.0, 0.0, 1.25])  # on the default corridor's centre line
    for i in range(30):
        h.feed_pose(PoseMeasurement(T0 + 0.01 * i, here, np.array([0.0, 0.0, 0.0, 1.0])),
                    "initialised" if i == 0 else "updated")
    assert h.spin_until(lambda: len(h.odometry) == 30)
    for i in range(30):  # mocap gone; vision says 0.3 of the half width left, 0.2 up
        msg = Vector3Stamped()
        msg.header.stamp = s_to_stamp(T0 + 0.35 + i / 30)
        msg.vector.y, msg.vector.z = 0.3, 0.2
        before = h.counter("vision_fused")
        h.offsets.publish(msg)
        assert h.spin_until(lambda b=before: h.counter("vision_fused") > b, 5.0)
    assert h.spin_until(lambda: len(h.odometry) == 60)
    last = odometry_to_estimate(h.odometry[-1])
    assert last.stamp_s == pytest.approx(T0 + 0.35 + 29 / 30)
    np.testing.assert_allclose(last.position_m[1:], [0.3, 1.25 + 0.2 * 1.25], atol=0.03)


def test_on_vision_odometry_alone_the_estimate_is_predicted_to_now(
        harness: Callable[..., Harness]) -> None:
    """Mocap stops; /vision/odometry (y, z, distance, yaw) carries on, 10 Hz, 0.1 s late:
    the odometry is the estimate predicted to now (the camera paces how far: vision_lead_s
    past the newest /vision/rotation), it follows the vehicle along the corridor, and a
    frame 0.5 m off laterally is rejected and counted."""
    from geometry_msgs.msg import QuaternionStamped

    from uav_corridor.common.corridor import CorridorGeometry
    from uav_corridor.common.measurements import CorridorOdometryMeasurement
    from uav_corridor.ros.conversions.vision_odometry import vision_odometry_to_msg

    h = harness(use_sim_time=True, vision__enabled=True, vision__input="odometry",
                vision_lead_s=0.3)
    corridor, level = CorridorGeometry(), np.array([0.0, 0.0, 0.0, 1.0])
    vision = h.probe.create_publisher(Odometry, topics.VISION_ODOMETRY, qos.STATE)
    frames = h.probe.create_publisher(QuaternionStamped, topics.ROTATION, qos.STATE)
    assert h.spin_until(lambda: vision.get_subscription_count() > 0, 10.0)

    def world(t: float) -> np.ndarray:  # 0.2 m/s along the corridor from its entrance
        return corridor.to_world((0.2 * (t - T0), 0.3, 0.0))

    for i in range(50):
        h.set_time(T0 + 0.01 * i)
        h.feed_pose(PoseMeasurement(T0 + 0.01 * i, world(T0 + 0.01 * i), level),
                    "initialised" if i == 0 else "updated")
    # the node has handled the poses; their odometry may still be on its way to the probe
    assert h.spin_until(lambda: bool(h.odometry) and stamp_to_s(
        h.odometry[-1].header.stamp) == pytest.approx(T0 + 0.49, abs=1e-6), 5.0)
    for k in range(1, 31):
        stamp, now = T0 + 0.5 + 0.1 * k, T0 + 0.6 + 0.1 * k
        h.set_time(now)
        x = 0.2 * (stamp - T0)
        m = CorridorOdometryMeasurement(stamp, 5.0 + x, 1.0, 0.3 + (0.5 if k == 20 else 0.0),
                                        0.0, (0.015, 0.019), level, 0.006)
        frames.publish(QuaternionStamped(header=vision_odometry_to_msg(
            m, s_to_stamp(stamp), "corridor", "base_link").header))
        before = len(h.odometry)
        vision.publish(vision_odometry_to_msg(m, s_to_stamp(stamp), "corridor", "base_link"))
        # outputs of the previous step (a prediction timer's too) may still be arriving
        assert h.spin_until(lambda b=before, t=now: len(h.odometry) > b and stamp_to_s(
            h.odometry[-1].header.stamp) >= t - 1e-6, 5.0), k
        assert stamp_to_s(h.odometry[-1].header.stamp) == pytest.approx(now, abs=1e-6)
    assert h.counter("vision_position_rejected") == 1
    last = odometry_to_estimate(h.odometry[-1])
    np.testing.assert_allclose(corridor.to_corridor(last.position_m),
                               (0.2 * (last.stamp_s - T0), 0.3, 0.0), atol=0.03)
    h.set_time(T0 + 0.6 + 3.0 + 1.0)  # the camera 1 s behind: no prediction beyond its lead
    assert h.spin_until(lambda: False, 0.2) is False
    assert stamp_to_s(h.odometry[-1].header.stamp) <= T0 + 0.5 + 3.0 + 0.3 + 1e-6


def test_a_short_dropout_is_predicted_through_a_long_one_is_not(
        harness: Callable[..., Harness]) -> None:
    h = harness(use_sim_time=True, predict_after_s=0.03, max_gap_s=0.5)
    velocity = np.array([0.4, -0.2, 0.1])
    level = np.array([0.0, 0.0, 0.0, 1.0])

    def pose(t: float) -> PoseMeasurement:
        return PoseMeasurement(t, np.array([1.0, 0.0, 1.0]) + velocity * (t - T0), level)

    for i in range(101):  # 1 s of poses at 100 Hz, on sim time
        h.set_time(T0 + 0.01 * i)
        h.feed_pose(pose(T0 + 0.01 * i), "initialised" if i == 0 else "updated")
    assert h.spin_until(lambda: len(h.odometry) == 101)
    assert h.counter("predicted") == 0  # none while poses come
    last = T0 + 1.0
    for k in range(1, 9):  # 0.4 s of silence: predictions stamped last + silence
        h.set_time(last + 0.05 * k)
        assert h.spin_until(lambda k=k: stamp_to_s(h.odometry[-1].header.stamp)
                            == pytest.approx(last + 0.05 * k, abs=0.011), 5.0), k
    predicted = odometry_to_estimate(h.odometry[-1])
    np.testing.assert_allclose(predicted.position_m, pose(predicted.stamp_s).position_m,
                               atol=0.01)
    np.testing.assert_allclose(predicted.velocity_m_s, velocity, atol=0.02)
    # the pose after a 0.45 s gap updates the estimate (no restart)
    h.set_time(last + 0.45)
    h.feed_pose(pose(last + 0.45), "updated")
    assert h.counter("reinitialised_gap") == 0
    # then silence beyond max_gap_s: predictions stop at 0.5 s, the next pose restarts
    last += 0.45
    h.set_time(last + 0.45)
    assert h.spin_until(lambda: stamp_to_s(h.odometry[-1].header.stamp) > last + 0.4, 5.0)
    h.set_time(last + 0.8)
    h.set_time(last + 1.0)
    count = len(h.odometry)
    h.set_time(last + 1.2)
    assert h.spin_until(lambda: False, 0.3) is False and len(h.odometry) == count
    assert stamp_to_s(h.odometry[-1].header.stamp) <= last + 0.5 + 1e-9
    h.set_time(last + 1.3)
    h.feed_pose(pose(last + 1.3), "reinitialised_gap")


def test_node_process_refuses_a_bad_parameter_with_one_line(node_process: Callable[..., Any]
                                                            ) -> None:
    proc = node_process("velocity_observer", "-p", "observer.poles_rad_s:=[-5.0, 3.0]")
    assert proc.proc.wait(30) == 2
    lines = [line for line in proc.output().splitlines() if line.strip()]
    assert len(lines) == 1
    assert "negative" in lines[0]


@pytest.mark.slow
@pytest.mark.realdata
def test_real_flight_replayed_through_bridge_and_observer(
        ros_context: Any, executor: Any, spin_until: Callable[..., bool], udp_port: int) -> None:
    """The real EuRoC Vicon poses, replayed as a Vicon UDP stream with their recorded timing,
    through mocap_bridge and velocity_observer (body offset from T_BS): the odometry
    velocity against the ground truth."""
    import threading

    import rclpy

    from uav_corridor.estimation import euroc
    from uav_corridor.ros.mocap_bridge import MocapBridge
    from uav_corridor.tools.replay_mocap import ViconReplayer
    from uav_corridor.util.paths import DataNotFoundError

    try:
        folder = euroc.sequence_dir()
    except DataNotFoundError as exc:
        pytest.skip(str(exc))
    vicon = euroc.load_vicon(folder / "vicon0" / "data.csv")
    truth = euroc.load_groundtruth(folder / "state_groundtruth_estimate0" / "data.csv")
    translation, rotation = euroc.body_in_marker(euroc.load_t_bs(folder / "vicon0" /
                                                                  "sensor.yaml"))
    clock_offset = euroc.align_clock_offset_s(euroc.to_body(vicon, translation, rotation), truth)
    segment = vicon.slice_s(20.0, 10.0)

    bridge = MocapBridge(context=ros_context, parameter_overrides=node_parameters(
        "mocap_bridge", port=udp_port))
    observer = VelocityObserver(context=ros_context, parameter_overrides=node_parameters(
        "velocity_observer", body__translation_m=list(translation),
        body__rotation_xyzw=list(rotation),
        predict_after_s=0.0))  # the filter's own estimates: no extrapolation when it stutters
    probe = rclpy.create_node("probe", context=ros_context)
    odometry: list[Odometry] = []
    probe.create_subscription(Odometry, topics.ODOMETRY, odometry.append, qos.STATE)
    for node in (bridge, observer, probe):
        executor.add_node(node)
    assert spin_until(lambda: probe.count_publishers(topics.ODOMETRY) > 0, 10.0)
    sent: list[tuple[int, float]] = []
    replayer = ViconReplayer(segment, "127.0.0.1", udp_port)
    thread = threading.Thread(target=lambda: replayer.run(
        on_sent=lambda i, wall: sent.append((i, wall))), daemon=True)
    thread.start()
    assert spin_until(lambda: not thread.is_alive(), 60.0)
    spin_until(lambda: len(odometry) >= len(segment), 2.0)
    assert len(odometry) >= 0.9 * len(segment)  # MOCAP QoS keeps the newest pose only
    # receive stamp -> recording time (via the send log) -> ground-truth clock
    send_wall = np.array([w for _, w in sent])
    recorded_s = segment.t_s[[i for i, _ in sent]]
    estimates = [odometry_to_estimate(m) for m in odometry]
    t_truth = np.interp([e.stamp_s for e in estimates], send_wall, recorded_s) - clock_offset
    velocity = np.array([e.velocity_m_s for e in estimates])
    rms = velocity_rms(t_truth, velocity, truth.t_s, truth.velocity_m_s)
    assert rms <= 0.07
    assert observer.diagnostics.health.counters["reinitialised_gap"] == 0


@pytest.mark.slow
def test_with_sim_node_against_its_ground_truth(
        ros_context: Any, executor: Any, spin_until: Callable[..., bool], udp_port: int,
        node_process: Callable[..., Any]) -> None:
    """sim_node (Vicon stream out, DSM2 receiver in) -> mocap_bridge -> velocity_observer,
    each its own process as in the lab, all on sim time. The test flies the
    vehicle open loop over the DSM2 link and publishes the same commands for the observer's
    known input; the odometry is compared with /sim/ground_truth."""
    import socket

    import rclpy
    from rclpy.parameter import Parameter

    from uav_corridor.common.platform import load_platform
    from uav_corridor.control.radio import DsmEncoder
    from uav_corridor.protocols.dsm import FIRMWARE_MAPPINGS, DsmFormat
    from uav_corridor.protocols.rc import StickMapping
    from uav_corridor.util.net import free_udp_port

    platform = load_platform("micro_quad")
    dsm_port = free_udp_port()
    sim = node_process("sim_node", "-p", "camera.enabled:=false", "-p", "seed:=4",
                       "-p", f"vicon.port:={udp_port}", "-p", f"radio.dsm2_port:={dsm_port}",
                       "-p", "radio.mavlink_port:=0", "-p", "platform:=micro_quad",
                       "-p", "real_time_factor:=0.5")  # slack for a loaded machine
    bridge = node_process("mocap_bridge", "-p", f"port:={udp_port}", "-p",
                          "stream.latency_s:=0.004", "-p", "use_sim_time:=true")
    observer = node_process("velocity_observer", "-p", "use_sim_time:=true", "-p",
                            f"command.max_thrust_accel_m_s2:={platform.max_thrust_accel_m_s2}")
    probe = rclpy.create_node("probe", context=ros_context, parameter_overrides=[
        Parameter("use_sim_time", value=True)])
    odometry: list[Odometry] = []
    truth: list[Odometry] = []
    probe.create_subscription(Odometry, topics.ODOMETRY, odometry.append, qos.STATE)
    probe.create_subscription(Odometry, topics.SIM_GROUND_TRUTH, truth.append, qos.STATE)
    commands = probe.create_publisher(Joy, topics.COMMAND, qos.COMMAND)
    radio = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    encoder = DsmEncoder(DsmFormat.DSM2_2048_11MS, FIRMWARE_MAPPINGS["px4"])
    sticks = StickMapping()

    start: list[float] = []  # sim time of the first command: the plan starts there

    def fly() -> None:
        if not odometry:
            return  # the plan starts once the whole graph is up
        t = probe.get_clock().now().nanoseconds * 1e-9
        start[:] = start or [t]
        cmd = tr.open_loop_flight(t - start[0], platform.hover_thrust_fraction)
        radio.sendto(encoder.next_frame(sticks.command_to_us(cmd)), ("127.0.0.1", dsm_port))
        commands.publish(command_to_joy(cmd))

    probe.create_timer(0.011, fly)
    executor.add_node(probe)
    try:
        assert spin_until(lambda: bool(start and truth)
                          and stamp_to_s(truth[-1].header.stamp) > start[0] + 7.0, 150.0)
    finally:
        radio.close()
    assert sim.alive() and bridge.alive() and observer.alive()
    estimates = [odometry_to_estimate(m) for m in odometry]
    true_states = [odometry_to_estimate(m) for m in truth]
    t_true = np.array([s.stamp_s for s in true_states])
    v_true = np.array([s.velocity_m_s for s in true_states])
    t = np.array([e.stamp_s for e in estimates])
    v = np.array([e.velocity_m_s for e in estimates])
    keep = (t >= start[0] + 2.0) & (t <= t_true[-1])  # climbing, braking, tilting
    assert keep.sum() > 250  # of ~500: a loaded machine drops poses (newest-only QoS)
    assert np.abs(v_true[t_true >= start[0] + 2.0]).max(axis=0).min() > 0.3  # flew on each axis
    # The bridge stamps each pose with its sim-time clock, only as fresh as the last /clock
    # it processed, and the newest-only MOCAP QoS drops poses when a process falls behind:
    # at real time on a loaded machine this costs 0.02-0.1 m/s, at half speed 0.017-0.034 (the
    # same flight without ROS in between: test_sim_accuracy.py, 0.012-0.016 m/s).
    assert velocity_rms(t[keep], v[keep], t_true, v_true, skip_s=0.0) <= 0.05
