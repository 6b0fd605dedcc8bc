"""tools.flights.replay: the comparison's math, the played inputs, the flight directory's
checks and the CLI's errors (no ROS graph: a replay takes a recorded flight, > 45 s)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from sensor_msgs.msg import PointCloud2

from uav_corridor.bag.reader import BagReader
from uav_corridor.bag.writer import BagWriter
from uav_corridor.cli.main import main
from uav_corridor.tools.flights.replay import (
    NODES,
    ReplayError,
    compare,
    estimation_graph,
    flight_bag,
    position_difference,
    processed_inputs,
    vision_window,
)
from uav_corridor.tools.samples.messages import image_message, pose_message, stamp

T0_NS = 10_000_000_000


def _line(t_s: np.ndarray) -> np.ndarray:
    """A path through the corridor, linear in time (interpolation is exact on it)."""
    return np.column_stack([0.4 * t_s, 0.1 * t_s - 1.0, np.full_like(t_s, 1.2)])


@pytest.mark.parametrize(("offset_m", "rms_m"), [
    ((0.01, 0.0, 0.0), 0.01), ((0.03, 0.04, 0.0), 0.05), ((0.0, 0.0, -0.002), 0.002)])
def test_a_constant_offset_gives_its_norm(offset_m: tuple[float, float, float],
                                          rms_m: float) -> None:
    t = np.arange(0.0, 10.0, 0.01)
    c = position_difference(t, _line(t) + offset_m, t, _line(t))
    assert c.samples == len(t)
    assert c.rms_m == pytest.approx(rms_m)
    assert c.max_m == pytest.approx(rms_m)
    assert c.rms_axes_m == pytest.approx(tuple(abs(v) for v in offset_m))


def test_the_other_is_interpolated_at_the_reference_stamps() -> None:
    t_ref = np.arange(1.0, 9.0, 0.01)
    t_other = np.arange(0.0, 10.0, 0.0137)[::-1]  # other stamps, in another order
    c = position_difference(t_ref, _line(t_ref), t_other, _line(t_other))
    assert c.samples == len(t_ref)
    assert c.rms_m == pytest.approx(0.0, abs=1e-12)
    # a nearest-sample comparison would see the 0.4 m/s motion over up to 7 ms
    stepped = position_difference(t_ref, _line(t_ref), t_other[::2], _line(t_other[::2]))
    assert stepped.rms_m == pytest.approx(0.0, abs=1e-12)


def test_only_the_window_and_the_others_span_are_compared() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    ref = _line(t)
    ref[(t >= 4.0) & (t < 6.0), 1] += 0.02  # a 2 cm lateral difference in [4, 6) only
    inside = position_difference(t, ref, t, _line(t), 4.0, 6.0)
    assert inside.samples == 200
    assert inside.rms_m == pytest.approx(0.02) and inside.rms_axes_m[1] == pytest.approx(0.02)
    assert (inside.first_s, inside.last_s) == pytest.approx((4.0, 5.99))
    whole = position_difference(t, ref, t, _line(t))
    assert whole.rms_m == pytest.approx(0.02 * math.sqrt(0.2))
    # the other covers [2, 8] only: nothing outside it is extrapolated
    short = (t >= 2.0) & (t <= 8.0)
    part = position_difference(t, ref, t[short], _line(t[short]))
    assert part.samples == int(short.sum())
    assert part.rms_m == pytest.approx(0.02 * math.sqrt(200 / short.sum()))


def test_no_common_samples_is_said_not_zero() -> None:
    t = np.arange(0.0, 1.0, 0.1)
    for other_t in (np.zeros(0), t + 5.0):
        c = position_difference(t, _line(t), other_t, _line(other_t))
        assert c.samples == 0 and math.isnan(c.rms_m) and math.isnan(c.max_m)


def test_repeated_stamps_keep_their_first_sample() -> None:
    t = np.array([0.0, 1.0, 1.0, 2.0])
    other = np.array([[0.0, 0, 0], [1.0, 0, 0], [5.0, 0, 0], [2.0, 0, 0]])
    c = position_difference(np.array([0.5, 1.0, 1.5]), np.array(
        [[0.5, 0, 0], [1.0, 0, 0], [1.5, 0, 0]]), t, other)
    assert c.rms_m == pytest.approx(0.0)


def _odometry(t_s: float, position: np.ndarray) -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp(round(t_s * 1e9))
    msg.header.frame_id = "world"
    p = msg.pose.pose.position
    p.x, p.y, p.z = (float(v) for v in position)
    msg.pose.pose.orientation.w = 1.0
    return msg


def _odometry_bag(path: Path, t_s: np.ndarray, positions: np.ndarray) -> Path:
    with BagWriter(path) as writer:
        for t, p in zip(t_s, positions, strict=True):
            writer.write_message("/state/odometry", _odometry(t, p), round(t * 1e9))
    return path


def test_compare_reads_the_two_bags_odometry(tmp_path: Path) -> None:
    t = np.arange(10.0, 20.0, 0.01)
    flight = _odometry_bag(tmp_path / "flight", t, _line(t) + np.array([0.0, 0.006, 0.008]))
    t_replay = np.arange(9.0, 21.0, 0.023)
    replay = _odometry_bag(tmp_path / "replay", t_replay, _line(t_replay))
    c = compare(flight, replay, 12.0, 15.0)
    assert c.samples == 300
    assert c.rms_m == pytest.approx(0.01, rel=1e-6)
    assert c.rms_axes_m == pytest.approx((0.0, 0.006, 0.008), abs=1e-9)


def _segments(t_ns: int) -> PointCloud2:
    msg = PointCloud2()
    msg.header.stamp = stamp(t_ns)
    return msg


def test_only_the_frames_the_flights_vision_processed_are_played(tmp_path: Path) -> None:
    flight = tmp_path / "flight"
    with BagWriter(flight) as writer:
        for i in range(6):
            t_ns = T0_NS + i * 66_000_000
            writer.write_message("/camera/image_raw", image_message(i, t_ns), t_ns)
            writer.write_message("/mocap/uav/pose", pose_message(i, t_ns), t_ns)
            if i % 2 == 0:  # the vision skipped every other frame
                writer.write_message("/vision/segments", _segments(t_ns), t_ns + 30_000_000)
    inputs = tmp_path / "inputs.mcap"
    played = processed_inputs(flight, inputs)
    assert (played.images, played.frames, played.shared_stamps, played.missing) == (3, 3, 0, 0)
    played = [(m.topic, m.message.header.stamp) for m in BagReader(inputs).read()]
    images = [s.nanosec for topic, s in played if topic == "/camera/image_raw"]
    assert images == [(T0_NS + i * 66_000_000) % 1_000_000_000 for i in (0, 2, 4)]
    assert sum(topic == "/mocap/uav/pose" for topic, _ in played) == 6
    assert not any(topic == "/vision/segments" for topic, _ in played)


def test_a_burst_of_images_is_spread_and_the_bag_stays_in_order(tmp_path: Path) -> None:
    flight = tmp_path / "flight"
    with BagWriter(flight) as writer:  # three images logged at one instant, then poses
        for i in range(3):
            t_ns = T0_NS + i * 5_000_000
            writer.write_message("/camera/image_raw", image_message(i, t_ns), T0_NS)
            writer.write_message("/vision/segments", _segments(t_ns), T0_NS)
        for i in range(10):
            writer.write_message("/mocap/uav/pose", pose_message(i, T0_NS), T0_NS + i * 10**7)
    inputs = tmp_path / "inputs.mcap"
    assert processed_inputs(flight, inputs, spacing_s=0.03).images == 3
    played = [(raw.topic, raw.log_time_ns) for raw in BagReader(inputs).messages()]
    assert [t for topic, t in played if topic == "/camera/image_raw"] == [
        T0_NS, T0_NS + 30_000_000, T0_NS + 60_000_000]
    assert [t for _, t in played] == sorted(t for _, t in played)
    assert sum(topic == "/mocap/uav/pose" for topic, _ in played) == 10


def test_frames_lost_to_the_bag_and_shared_stamps_are_counted(tmp_path: Path) -> None:
    flight = tmp_path / "flight"
    with BagWriter(flight) as writer:
        for i, t_ns in enumerate((T0_NS, T0_NS, T0_NS + 66_000_000)):  # two share a stamp
            writer.write_message("/camera/image_raw", image_message(i, t_ns), T0_NS + i)
        for t_ns in (T0_NS, T0_NS + 66_000_000, T0_NS + 132_000_000):  # the last: no image
            writer.write_message("/vision/segments", _segments(t_ns), t_ns + 30_000_000)
    played = processed_inputs(flight, tmp_path / "inputs.mcap")
    assert (played.images, played.frames, played.shared_stamps, played.missing) == (3, 2, 1, 1)


def test_a_flight_without_vision_output_is_refused(tmp_path: Path) -> None:
    flight = tmp_path / "flight"
    with BagWriter(flight) as writer:
        writer.write_message("/camera/image_raw", image_message(0, T0_NS), T0_NS)
    with pytest.raises(ReplayError, match="no /vision/segments"):
        processed_inputs(flight, tmp_path / "inputs.mcap")


def test_a_flight_dir_without_a_bag_is_refused(tmp_path: Path) -> None:
    (tmp_path / "logs").mkdir()
    with pytest.raises(ReplayError, match=r"no flight bag in .*expected .*flight/"):
        flight_bag(tmp_path)


def test_a_missing_parameter_file_is_named(tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    logs.mkdir()
    for name in NODES[:-1]:
        (logs / f"{name}.params.yaml").write_text("/**:\n  ros__parameters: {}\n")
    with pytest.raises(ReplayError, match=f"no {NODES[-1]}.params.yaml"):
        estimation_graph(tmp_path, tmp_path / "out")
    (logs / f"{NODES[-1]}.params.yaml").write_text("/**:\n  ros__parameters: {}\n")
    spec = estimation_graph(tmp_path, tmp_path / "out")
    assert [n.name for n in spec.nodes] == [*NODES, "bag_recorder"] and spec.use_sim_time
    assert spec.nodes[0].params_files == (logs / f"{NODES[0]}.params.yaml",)


def test_the_vision_only_window_comes_from_the_report(tmp_path: Path) -> None:
    assert vision_window(tmp_path) is None
    report = tmp_path / "report.json"
    report.write_text(json.dumps({"metrics": {"vision_only": None}}))
    assert vision_window(tmp_path) is None
    report.write_text(json.dumps({"metrics": {"vision_only": {"start_s": 19.6,
                                                              "end_s": 41.1}}}))
    assert vision_window(tmp_path) == (19.6, 41.1)


def test_the_cli_says_what_is_missing_in_one_line(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["replay-estimate", str(tmp_path)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("uav-corridor replay-estimate: error: no flight bag in")
    assert len(err.splitlines()) == 1
    with pytest.raises(SystemExit) as exit_info:
        main(["replay-estimate", str(tmp_path), "--rate", "0"])
    assert exit_info.value.code == 2
    assert "--rate 0 must be positive" in capsys.readouterr().err
