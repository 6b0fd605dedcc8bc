"""Property-based fuzzing (hypothesis, derandomized) of the parsers of outside data.

These extend the per-module tests (test/protocols, test/sim, test/graph, ...) with what they
do not cover: structure-level inputs with hostile field values (NaN, inf, extremes, wrong
sizes, unknown ids), the counting invariants of the stream readers (every datagram lands in
exactly one counter), the allow-lists, and loaders fed arbitrary YAML values.
"""

from __future__ import annotations

import collections
import math
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as apm
from pymavlink.dialects.v20 import common as mavlink

from uav_corridor.common.camera_model import CameraInfoError, CameraModel
from uav_corridor.graph.spec import GraphFileError, parse_graph
from uav_corridor.mocap.stream import MocapStream, MocapStreamConfig
from uav_corridor.protocols import dsm_stream, vicon
from uav_corridor.protocols.mavlink import GroundStation, summarise
from uav_corridor.protocols.rc import StickMapping
from uav_corridor.sim.mavlink_vehicle import MavlinkVehicle
from uav_corridor.sim.radio import DsmReceiver
from uav_corridor.tools.fuzz.engine import Failure, PropertyViolationError
from uav_corridor.tools.fuzz.file_targets import write_small_bag
from uav_corridor.util.paths import config_dir

from .support import fuzz_settings, known

any_float = st.floats(allow_nan=True, allow_infinity=True)
any_float32 = st.floats(allow_nan=True, allow_infinity=True, width=32)  # MAVLink floats
senders = st.sampled_from(["127.0.0.1", "127.0.0.2", "192.168.1.20", "::1", ""])


def tolerate_known(target: str, exc: BaseException) -> None:
    """Re-raise unless the exception is a finding already reported (support.FINDINGS)."""
    if not known(Failure(target, 0, f"{type(exc).__name__}: {exc}", "")):
        raise exc


# --- Vicon -----------------------------------------------------------------------------------

vicon_items = st.tuples(
    st.sampled_from([0, 0, 0, 1, 255]),                  # item id
    st.sampled_from([72, 72, 72, 0, 71, 73, 65535]),     # declared size
    st.binary(max_size=24),                              # name bytes (any, NUL-padded)
    st.lists(any_float, min_size=6, max_size=6))


@fuzz_settings(400)
@given(st.integers(0, 2**32 - 1), st.lists(vicon_items, max_size=6), st.integers(0, 6),
       st.sampled_from([0, 0, 1024, 100]))
def test_vicon_structured_datagrams(fuzz_cases: collections.Counter, frame: int, items: list,
                                    declared_extra: int, pad_to: int) -> None:
    fuzz_cases["vicon.decode (hypothesis)"] += 1
    data = struct.pack("<IB", frame, min(255, len(items) + declared_extra % 2))
    for item_id, size, name, values in items:
        data += struct.pack("<BH", item_id, size) + name.ljust(24, b"\0")
        data += struct.pack("<6d", *values)
    if pad_to > len(data):
        data = data.ljust(pad_to, b"\0")
    try:
        packet = vicon.decode(data)
    except vicon.ViconPacketError as exc:
        assert str(exc)
        return
    assert packet.frame_number == frame
    for obj in packet.objects:
        assert obj.name and all(map(math.isfinite, obj.translation_mm + obj.rotation_xyz_rad))
        assert np.all(np.isfinite(obj.quaternion_xyzw()))


@fuzz_settings(150)
@given(st.lists(st.tuples(senders, st.integers(-1500, 1500), st.booleans(),
                          st.sampled_from([0.0, 0.01, -1.0, 1e9])), min_size=1, max_size=40))
def test_mocap_stream_counts_every_datagram_once_and_honours_the_allow_list(
        fuzz_cases: collections.Counter,
        events: list) -> None:
    fuzz_cases["mocap.stream (hypothesis)"] += len(events)
    stream = MocapStream(MocapStreamConfig(allowed_senders=("127.0.0.1",)))
    frame, t_s = 5000, 0.0
    keys = ("rejected_sender", "malformed", "duplicate", "out_of_order", "frames")
    for index, (sender, step, damaged, dt) in enumerate(events, start=1):
        frame = max(0, frame + step)
        t_s += dt
        obj = vicon.ViconObject("uav", (1000.0, 2.0, 3.0), (0.1, 0.2, 0.3))
        data = vicon.encode(vicon.ViconPacket(frame, (obj,)), pad_to=1024)
        if damaged:
            data = data[:-1] + b"\x01"
        poses = stream.ingest(data, sender, t_s)
        assert sum(stream.counters[k] for k in keys) == index
        if sender != "127.0.0.1" or damaged:
            assert poses == []
        for pose in poses:
            assert np.allclose(pose.measurement.position_m, [1.0, 0.002, 0.003])
    rejected = sum(1 for s, *_ in events if s != "127.0.0.1")
    assert stream.counters["rejected_sender"] == rejected


# --- DSM -------------------------------------------------------------------------------------

@fuzz_settings(400)
@given(st.integers(0, 255), st.sampled_from([0x01, 0x12, 0xA2, 0xB2]),
       st.lists(st.integers(0, 0xFFFF), min_size=7, max_size=7), senders)
def test_dsm_receiver_any_frame_with_a_known_system_byte(fuzz_cases: collections.Counter,
                                                         fades: int, system: int,
                                                         words: list[int], sender: str) -> None:
    fuzz_cases["sim.radio.DsmReceiver (hypothesis)"] += 1
    receiver = DsmReceiver(StickMapping())
    frame = bytes([fades, system]) + struct.pack(">7H", *words)
    out = None
    for _ in range(2):  # the second frame completes channels the first one set
        out = receiver.feed(frame, sender, 1.0)
    assert sum(receiver.counters[k] for k in ("rejected_sender", "malformed", "frames")) == 2
    if out is not None:
        cmd = out.command
        assert sender == "127.0.0.1"
        assert cmd.is_finite() and 0.0 <= cmd.thrust <= 1.0
        assert abs(cmd.roll_rad) <= StickMapping().max_tilt_rad + 1e-9


@fuzz_settings(200)
@given(st.lists(st.binary(min_size=16, max_size=16), min_size=1, max_size=30),
       st.floats(0.0, 30_000.0), st.floats(-1e12, 1e12))
def test_dsm_stream_decoder_with_any_frame_timing(fuzz_cases: collections.Counter,
                                                  frames: list[bytes], period_us: float,
                                                  start_us: float) -> None:
    fuzz_cases["dsm.stream (hypothesis)"] += len(frames)
    decoder = dsm_stream.DsmStreamDecoder()
    for k, frame in enumerate(frames):
        for result in decoder.feed_bytes(frame, start_us + k * period_us):
            assert all(903 <= v <= 2097 for v in result.values_us)
    assert decoder.drops >= 0 and decoder.bits in (0, 10, 11)


# --- MAVLink ---------------------------------------------------------------------------------

GCS = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)


@fuzz_settings(400)
@given(st.integers(0, 255), st.integers(0, 255),
       st.lists(any_float32, min_size=4, max_size=4), any_float32, any_float32, st.booleans())
def test_vehicle_set_attitude_target_with_hostile_fields(fuzz_cases: collections.Counter,
                                                         target: int, mask: int, q: list[float],
                                                         yaw_rate: float, thrust: float,
                                                         v1: bool) -> None:
    fuzz_cases["sim.MavlinkVehicle (hypothesis)"] += 1
    vehicle = MavlinkVehicle(StickMapping())
    GCS.WIRE_PROTOCOL_VERSION = "1.0" if v1 else "2.0"
    msg = GCS.set_attitude_target_encode(0, target, 1, mask, q, 0.0, 0.0, yaw_rate, thrust)
    out = vehicle.feed(bytes(msg.pack(GCS)), ("127.0.0.1", 14550), 2.0)
    GCS.WIRE_PROTOCOL_VERSION = "2.0"
    assert vehicle.counters["messages"] == 1 and vehicle.counters["bad_data"] in (0, 1)
    for radio in out:
        cmd = radio.command
        assert cmd.is_finite() and 0.0 <= cmd.thrust <= 1.0
        assert radio.yaw_rad is None or math.isfinite(radio.yaw_rad)
    if not all(map(math.isfinite, [*q, yaw_rate, thrust])) and not mask & 0x80:
        assert out == []  # a non-finite setpoint is never flown


@fuzz_settings(300)
@given(st.lists(st.integers(-32768, 32767), min_size=4, max_size=4), st.integers(0, 65535),
       any_float32, st.sampled_from(["127.0.0.1", "127.0.0.2"]))
def test_vehicle_manual_control_and_arming_with_any_values(fuzz_cases: collections.Counter,
                                                           axes: list[int], buttons: int,
                                                           param1: float, sender: str) -> None:
    fuzz_cases["sim.MavlinkVehicle (hypothesis)"] += 1
    vehicle = MavlinkVehicle(StickMapping())
    data = bytes(GCS.manual_control_encode(1, *axes, buttons).pack(GCS))
    data += bytes(GCS.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                          param1, 0, 0, 0, 0, 0, 0).pack(GCS))
    out = vehicle.feed(data, (sender, 14550), 1.0)
    if sender != "127.0.0.1":
        assert out == [] and vehicle.counters["rejected_sender"] == 1
        return
    assert len(out) == 2
    for radio in out:
        assert radio.command.is_finite() and 0.0 <= radio.command.thrust <= 1.0
    assert out[1].command.armed is (param1 >= 0.5)  # NaN never arms


@fuzz_settings(300)
@given(st.integers(0, 255), st.integers(0, 255), st.integers(0, 255),
       st.lists(any_float32, min_size=6, max_size=6), st.binary(max_size=40))
def test_ground_station_telemetry_with_hostile_fields(fuzz_cases: collections.Counter,
                                                      mav_type: int, autopilot: int,
                                                      base_mode: int, attitude: list[float],
                                                      garbage: bytes) -> None:
    fuzz_cases["mavlink.GroundStation (hypothesis)"] += 1
    vehicle = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    station = GroundStation(None, target_system=0)
    data = bytes(vehicle.heartbeat_encode(mav_type, autopilot, base_mode, 0, 0).pack(vehicle))
    data += garbage + bytes(vehicle.attitude_encode(1000, *attitude).pack(vehicle))
    station.receive(data, 5.0)
    station.receive(garbage, 5.5)
    summary = summarise(station, 6.0)
    assert summary["link"] in ("waiting", "connected")
    assert station.stats.by_type["HEARTBEAT"] == 1  # (garbage may delay what follows: M1)


# --- YAML files --------------------------------------------------------------------------------

yaml_leaf = (st.none() | st.booleans() | st.integers(-(10**30), 10**30) | any_float
             | st.text(max_size=6))
yaml_value = st.recursive(yaml_leaf, lambda kids: st.lists(kids, max_size=10)
                          | st.dictionaries(st.text(max_size=4) | st.integers(0, 3), kids,
                                            max_size=4), max_leaves=20)
CAMERA = CameraModel(200.0, 200.0, 159.5, 119.5, 320, 240).to_camera_info_dict()


@fuzz_settings(500)
@given(st.dictionaries(st.sampled_from(sorted(CAMERA)), yaml_value, max_size=4),
       st.lists(st.sampled_from(sorted(CAMERA)), max_size=2))
def test_camera_info_dict_with_any_values(fuzz_cases: collections.Counter, replaced: dict,
                                          removed: list) -> None:
    fuzz_cases["vision.CameraModel.from_camera_info_dict (hypothesis)"] += 1
    data = {k: v for k, v in {**CAMERA, **replaced}.items() if k not in removed}
    try:
        model = CameraModel.from_camera_info_dict(data)
        model.undistort_pixels(np.array([[1.0, 2.0]]))
    except CameraInfoError:
        return
    except Exception as exc:
        tolerate_known("vision.CameraModel.load", exc)
        return
    assert model.fx > 0 and model.fy > 0 and model.width > 0 and model.height > 0


names = st.sampled_from(["a", "vicon", "a b", "abc\n", "1x", "", "_n"]) | st.text(max_size=5)
node_entry = st.fixed_dictionaries({"node": st.sampled_from(["mocap_bridge", "sim_node", "x"])},
                                   optional={"name": names, "namespace": names,
                                             "restart": st.sampled_from(["never", "always", 1]),
                                             "max_restarts": st.integers(-2, 3) | st.booleans(),
                                             "parameters": yaml_value, 0: st.none(),
                                             "colour": st.none()})


@fuzz_settings(500)
@given(st.lists(node_entry, min_size=1, max_size=3),
       st.dictionaries(st.text(max_size=4), st.text(max_size=4), max_size=2),
       st.dictionaries(st.integers(0, 2) | st.sampled_from(["colour"]), st.none(), max_size=2))
def test_graph_with_hostile_entries(fuzz_cases: collections.Counter, nodes: list,
                                    environment: dict, extra: dict) -> None:
    fuzz_cases["graph.parse_graph (hypothesis)"] += 1
    data = {"graph": "g", "nodes": nodes, "environment": environment, **extra}
    try:
        spec = parse_graph(data, (config_dir(),))
    except GraphFileError:
        return
    except Exception as exc:
        tolerate_known("graph.load_graph", exc)
        return
    for node in spec.nodes:
        if "\n" in node.name or "\n" in node.namespace:
            tolerate_known("graph.load_graph", PropertyViolationError(
                f"invalid node name {node.name!r}"))
    for key, value in spec.environment.items():
        if "=" in key or "\0" in key + value or not key:
            tolerate_known("graph.load_graph", PropertyViolationError(
                f"environment {spec.environment!r}"))


# --- MCAP ----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def small_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[bytes, list]:
    path = tmp_path_factory.mktemp("bag") / "small.mcap"
    written = write_small_bag(path)
    return path.read_bytes(), written


def test_bag_cut_anywhere_reads_a_prefix_of_what_was_written(
        small_bag: tuple[bytes, list], tmp_path: Path, fuzz_cases: collections.Counter) -> None:
    from uav_corridor.bag.errors import BagFormatError
    from uav_corridor.bag.reader import BagReader

    data, written = small_bag
    cuts = sorted({*range(0, len(data), max(1, len(data) // 60)), 8, 9, len(data) - 1})
    lengths = []
    for cut in cuts:
        path = tmp_path / f"cut_{cut}.mcap"
        path.write_bytes(data[:cut])
        try:
            reader = BagReader(path)
        except BagFormatError:
            assert cut < 8  # only a file without the whole magic is not a bag at all
            continue
        got = [(m.topic, m.time_ns) for m in reader.read()]
        assert got == written[:len(got)]
        assert reader.problems or cut == len(data)
        lengths.append(len(got))
    fuzz_cases["bag.BagReader (truncation sweep)"] += len(cuts)
    assert lengths == sorted(lengths) and lengths[-1] > lengths[0]
