"""The MOCA room's Vicon stream: layout, noise, latency, drops, occlusion, capture volume."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.sim.vicon_sender import ViconConfig, ViconEmitter
from uav_corridor.sim.world import RoomConfig, capture_volume

Decoder = Callable[[bytes], tuple[int, list[tuple[str, np.ndarray, np.ndarray]]]]
POSE = ((1.25, -0.5, 1.1), tuple(Rotation.from_euler("ZYX", [0.7, -0.1, 0.2]).as_quat()))


def angle_between(a: Rotation, b: Rotation) -> float:
    return float(np.linalg.norm((a.inv() * b).as_rotvec()))


def emitter(seed: int = 0, **changes: object) -> ViconEmitter:
    return ViconEmitter(replace(ViconConfig(), **changes), np.random.default_rng(seed))


def test_noise_free_packet_decodes_to_the_pose(decode_vicon: Decoder,
                                               vicon_rotation: Callable) -> None:
    vicon = emitter(position_noise_m=0.0, rotation_noise_rad=0.0, latency_s=0.0)
    vicon.capture(0.37, *POSE)
    (frame,) = vicon.due(0.37)
    assert len(frame.data) == 1024  # padded like Tracker
    number, objects = decode_vicon(frame.data)
    assert number == 37  # frame n is captured at n / rate
    (name, position, euler), = objects
    assert name == "uav"
    assert np.allclose(position, POSE[0], atol=1e-12)
    assert angle_between(vicon_rotation(euler), Rotation.from_quat(POSE[1])) < 1e-9


def test_noise_has_the_configured_spread(decode_vicon: Decoder,
                                         vicon_rotation: Callable) -> None:
    vicon = emitter(position_noise_m=0.002, rotation_noise_rad=0.01, latency_s=0.0,
                    pad_to_bytes=0)
    errors, angles = [], []
    for k in range(2000):
        vicon.capture(k / 100, *POSE)
        (frame,) = vicon.due(k / 100)
        _, ((_, position, euler),) = decode_vicon(frame.data)
        errors.append(position - POSE[0])
        angles.append((Rotation.from_quat(POSE[1]).inv() * vicon_rotation(euler)).as_rotvec())
    assert np.std(errors, axis=0) == pytest.approx([0.002] * 3, rel=0.1)
    assert np.abs(np.mean(errors, axis=0)).max() < 0.0002
    assert np.std(angles, axis=0) == pytest.approx([0.01] * 3, rel=0.1)


def test_latency_and_jitter_delay_without_reordering() -> None:
    vicon = emitter(latency_s=0.02, latency_jitter_s=0.03)
    sent: list[int] = []
    for step in range(1000):  # 1 kHz steps, frames every 10 ms
        t = step / 1000
        if step % 10 == 0:
            vicon.capture(t, *POSE)
        for frame in vicon.due(t):
            assert t - frame.capture_s >= 0.02 - 1e-9
            assert frame.send_s <= t + 1e-9
            sent.append(frame.frame_number)
    assert sent == sorted(sent) and len(sent) > 90
    assert vicon.due(10.0)  # the rest is still queued, none lost


def test_drops_leave_gaps_in_the_frame_numbers(decode_vicon: Decoder) -> None:
    vicon = emitter(drop_probability=0.3, latency_s=0.0)
    numbers = []
    for k in range(1, 1001):
        vicon.capture(k / 100, *POSE)
        numbers += [decode_vicon(f.data)[0] for f in vicon.due(k / 100)]
    assert vicon.counters["dropped"] == 1000 - len(numbers)
    assert 0.25 < vicon.counters["dropped"] / 1000 < 0.35
    assert set(numbers) < set(range(1, 1001))


def test_occlusions_send_all_zero_values_in_bursts(decode_vicon: Decoder) -> None:
    vicon = emitter(occlusion_probability=0.02, occlusion_duration_s=0.1, latency_s=0.0)
    occluded = []
    for k in range(3000):
        vicon.capture(k / 100, *POSE)
        (frame,) = vicon.due(k / 100)
        _, ((name, position, euler),) = decode_vicon(frame.data)
        zero = not position.any() and not euler.any()
        assert zero == frame.occluded and name == "uav"
        occluded.append(zero)
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, np.array(occluded, int), 0])))[::2]
    assert len(runs) > 10 and np.median(runs) >= 9  # 0.1 s bursts at 100 Hz


def test_outside_the_capture_volume_is_occluded() -> None:
    vicon = emitter(capture_volume_min_m=(-4.0, -4.0, 0.0), capture_volume_max_m=(4.0, 4.0, 3.0),
                    latency_s=0.0)
    assert not vicon.capture(0.01, (3.9, 0.0, 1.0), POSE[1]).occluded
    assert vicon.capture(0.02, (4.1, 0.0, 1.0), POSE[1]).occluded


def test_outside_the_rooms_coverage_the_object_is_sent_occluded(decode_vicon: Decoder) -> None:
    corridor = CorridorGeometry()  # entrance at x = 4 on the room's east wall
    volume = capture_volume(RoomConfig(capture_volume=True), corridor)
    assert volume is not None
    vicon = ViconEmitter(replace(ViconConfig(), latency_s=0.0), np.random.default_rng(0),
                         volume.contains)
    for k, (x, seen) in enumerate(((0.0, True), (3.9, True), (4.45, True), (4.55, False),
                                   (10.0, False), (4.3, True))):
        frame = vicon.capture(k / 100, (x, 0.2, 1.3), POSE[1])
        assert frame.occluded is not seen, x
        (_name, position, euler), = decode_vicon(frame.data)[1]
        # Tracker's occluded form: the object is listed, all six values zero
        assert (np.all(position == 0) and np.all(euler == 0)) is not seen
    assert vicon.counters["out_of_volume"] == 2


def test_same_seed_same_stream_other_seed_other_noise() -> None:
    def stream(seed: int) -> list[bytes]:
        vicon = emitter(seed, drop_probability=0.1, latency_s=0.0)
        out = []
        for k in range(200):
            vicon.capture(k / 100, *POSE)
            out += [f.data for f in vicon.due(k / 100)]
        return out

    assert stream(4) == stream(4)
    assert stream(4) != stream(5)


@pytest.mark.parametrize(("changes", "match"), [
    ({"capture_volume_min_m": (0.0, 0.0, 0.0)}, "must both be empty or have 3 values"),
    ({"capture_volume_min_m": (1.0, 0.0, 0.0), "capture_volume_max_m": (0.0, 1.0, 1.0)},
     "must exceed"),
])
def test_invalid_capture_volume(changes: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ViconConfig(**changes)
