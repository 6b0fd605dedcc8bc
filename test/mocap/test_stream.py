"""MocapStream: occlusion, ordering, restarts, allow-list, axis mapping, staleness."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uav_corridor.mocap.stream import MocapStream, MocapStreamConfig, ros_name
from uav_corridor.protocols import vicon


def datagram(frame: int, *objects: vicon.ViconObject) -> bytes:
    return vicon.encode(vicon.ViconPacket(frame, objects))


UAV = vicon.ViconObject("uav", (1000.0, 2000.0, 1500.0), (0.0, 0.0, 0.5))


def test_visible_objects_become_world_poses_stamped_minus_latency() -> None:
    stream = MocapStream(MocapStreamConfig(latency_s=0.004))
    poses = stream.ingest(datagram(1, UAV), "127.0.0.1", 10.0)
    assert len(poses) == 1
    pose = poses[0]
    assert pose.name == "uav" and pose.frame_number == 1
    assert pose.measurement.stamp_s == pytest.approx(9.996)
    np.testing.assert_allclose(pose.measurement.position_m, [1.0, 2.0, 1.5])
    yaw = Rotation.from_quat(pose.measurement.orientation_xyzw).as_euler("ZYX")[0]
    assert yaw == pytest.approx(0.5)


def test_occluded_objects_are_counted_not_published() -> None:
    stream = MocapStream()
    poses = stream.ingest(datagram(1, UAV, vicon.ViconObject.occluded_object("wand")),
                          "127.0.0.1", 0.0)
    assert [p.name for p in poses] == ["uav"]
    assert stream.objects["wand"].occlusions == 1 and stream.counters["occluded"] == 1


@pytest.mark.parametrize("frames, published, counter", [
    ((1, 1), 1, "duplicate"),
    ((5, 3), 1, "out_of_order"),
    ((5000, 2), 2, "restart"),
    ((1, 4), 2, "missed_frames"),
])
def test_frame_ordering(frames: tuple[int, int], published: int, counter: str) -> None:
    stream = MocapStream()
    n = sum(len(stream.ingest(datagram(f, UAV), "127.0.0.1", i * 0.01))
            for i, f in enumerate(frames))
    assert n == published
    assert stream.counters[counter] >= 1


def test_senders_outside_the_allow_list_and_garbage_are_dropped() -> None:
    stream = MocapStream()
    assert stream.ingest(datagram(1, UAV), "10.0.0.7", 0.0) == []
    assert stream.ingest(b"\xff" * 13, "127.0.0.1", 0.0) == []
    assert stream.counters["rejected_sender"] == 1 and stream.counters["malformed"] == 1
    anyone = MocapStream(MocapStreamConfig(allowed_senders=()))
    assert len(anyone.ingest(datagram(1, UAV), "10.0.0.7", 0.0)) == 1


def test_object_filter() -> None:
    stream = MocapStream(MocapStreamConfig(object_names=("wand",)))
    wand = vicon.ViconObject("wand", (1.0, 1.0, 1.0), (0.0, 0.0, 0.0))
    assert [p.name for p in stream.ingest(datagram(1, UAV, wand), "127.0.0.1", 0.0)] == ["wand"]


def test_axis_mapping_rotates_and_offsets_into_the_ros_world() -> None:
    config = MocapStreamConfig(world_from_vicon_rpy_rad=(0.0, 0.0, math.pi / 2),
                               world_from_vicon_offset_m=(0.0, 0.0, 0.1))
    pose = MocapStream(config).ingest(datagram(1, UAV), "127.0.0.1", 0.0)[0]
    np.testing.assert_allclose(pose.measurement.position_m, [-2.0, 1.0, 1.6], atol=1e-12)
    yaw = Rotation.from_quat(pose.measurement.orientation_xyzw).as_euler("ZYX")[0]
    assert yaw == pytest.approx(0.5 + math.pi / 2)


def test_staleness() -> None:
    stream = MocapStream(MocapStreamConfig(stale_timeout_s=0.05))
    assert stream.stale(0.0)
    stream.ingest(datagram(1, UAV), "127.0.0.1", 1.0)
    assert not stream.stale(1.04) and stream.stale(1.06)
    assert not stream.object_stale("uav", 1.04) and stream.object_stale("other", 1.04)


@pytest.mark.parametrize("name, token", [("uav", "uav"), ("Quad-1 v2", "Quad_1_v2"),
                                         ("7dof", "_7dof")])
def test_ros_name(name: str, token: str) -> None:
    assert ros_name(name) == token


@pytest.mark.parametrize("delays", ["late", "both"])
def test_frame_clock_stamps_are_free_of_arrival_jitter(delays: str) -> None:
    """Arrivals jitter by several ms (late only on a wall clock; both ways under a stale
    sim-time clock): the stamps keep the 10 ms frame spacing and sit at the mean delay."""
    rng = np.random.default_rng(1)
    low = 0.001 if delays == "late" else -0.004
    stream = MocapStream(MocapStreamConfig(frame_rate_hz=100.0))
    jitter = rng.uniform(low, 0.008, 600)
    receive = 50.0 + np.arange(600) * 0.01 + jitter
    stamps = np.array([stream.ingest(datagram(1000 + i, UAV), "127.0.0.1", t)[0]
                       .measurement.stamp_s for i, t in enumerate(receive)])
    spacing = np.diff(stamps[300:])
    assert np.abs(spacing - 0.01).max() < 1.5e-4
    assert np.std(spacing) < 0.02 * np.std(np.diff(receive[300:]))
    nominal = 50.0 + np.arange(600) * 0.01
    assert abs(np.mean(stamps[300:] - nominal[300:]) - np.mean(jitter)) < 0.001


def test_frame_clock_restarts_when_time_jumps() -> None:
    stream = MocapStream()
    first = stream.ingest(datagram(10, UAV), "127.0.0.1", 100.0)[0].measurement.stamp_s
    later = stream.ingest(datagram(11, UAV), "127.0.0.1", 5.0)[0].measurement.stamp_s  # reset
    assert first == pytest.approx(100.0) and later == pytest.approx(5.0)


def test_receive_stamp_mode() -> None:
    stream = MocapStream(MocapStreamConfig(stamp_mode="receive"))
    assert stream.ingest(datagram(7, UAV), "127.0.0.1", 3.21)[0].measurement.stamp_s == 3.21


def test_frame_number_stamp_mode_uses_the_synchronised_mocap_clock() -> None:
    stream = MocapStream(MocapStreamConfig(stamp_mode="frame_number", frame_rate_hz=100.0,
                                           frame_epoch_s=2.0, latency_s=0.004))
    pose = stream.ingest(datagram(150, UAV), "127.0.0.1", 99.0)[0]  # receive time ignored
    assert pose.measurement.stamp_s == pytest.approx(2.0 + 1.5 - 0.004)
