"""Regression tests of the bugs the fuzzing found (docs/reliability.md "Findings").

Each test states the expected behaviour. A newly found bug gets its test marked
xfail(strict=True) and an entry in support.FINDINGS until it is fixed; then both go, and the
test guards the fix. Every finding so far is fixed: F1-F6 (camera_info loader), M1 (MAVLink
ground station), C1 (future-stamped odometry), G1-G5 (graph loader); the socket findings
S1-S3 are guarded in test/security/test_sockets.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from uav_corridor.common.camera_model import CameraInfoError, CameraModel
from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.control.controller import Phase, PositionController, State
from uav_corridor.graph.spec import GraphFileError, load_graph, parse_graph
from uav_corridor.protocols.mavlink import GroundStation
from uav_corridor.util.paths import config_dir

CAMERA = CameraModel(200.0, 200.0, 159.5, 119.5, 320, 240).to_camera_info_dict()
DIRS = (config_dir(),)


def test_f1_camera_info_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "camera.yaml"
    path.write_bytes(b"image_width: 320\n\xff\xfe\n")
    with pytest.raises(CameraInfoError, match="camera_info"):
        CameraModel.load(path)


def test_f2_camera_info_deeply_nested(tmp_path: Path) -> None:
    path = tmp_path / "camera.yaml"
    path.write_text("camera_matrix: " + "[" * 2000)
    with pytest.raises(CameraInfoError):
        CameraModel.load(path)


@pytest.mark.parametrize("override", [
    {"image_width": float("inf")},
    {"camera_matrix": {"rows": 3, "cols": 3, "data": [10**400, 0, 1, 0, 1, 1, 0, 0, 1]}},
])
def test_f3_camera_info_overflow(override: dict) -> None:
    with pytest.raises(CameraInfoError, match="invalid camera_info"):
        CameraModel.from_camera_info_dict({**CAMERA, **override})


def test_f4_distortion_coefficients_as_a_list() -> None:
    with pytest.raises(CameraInfoError, match="distortion"):
        CameraModel.from_camera_info_dict({**CAMERA, "distortion_coefficients": [0.1, 0.2]})


def test_f5_distortion_length_checked_at_load() -> None:
    with pytest.raises(CameraInfoError, match="distortion"):
        CameraModel.from_camera_info_dict(
            {**CAMERA, "distortion_coefficients": {"rows": 1, "cols": 3, "data": [0.1] * 3}})


@pytest.mark.parametrize("width", [1.7, True])
def test_f6_image_size_must_be_an_integer(width: object) -> None:
    with pytest.raises(CameraInfoError, match="image"):
        CameraModel.from_camera_info_dict({**CAMERA, "image_width": width})


def test_g1_graph_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "g.yaml"
    path.write_bytes(b"graph: g\n\xff\n")
    with pytest.raises(GraphFileError):
        load_graph(path, config_dir())


def test_g2_graph_deeply_nested(tmp_path: Path) -> None:
    path = tmp_path / "g.yaml"
    path.write_text("graph: " + "[" * 2000)
    with pytest.raises(GraphFileError):
        load_graph(path, config_dir())


@pytest.mark.parametrize("data", [
    {"graph": "g", "nodes": [{"node": "sim_node"}], 1: None, "colour": None},
    {"graph": "g", "nodes": [{"node": "sim_node", 0: None, "colour": None}]},
])
def test_g3_unknown_keys_of_mixed_types(data: dict) -> None:
    with pytest.raises(GraphFileError, match="unknown"):
        parse_graph(data, DIRS)


@pytest.mark.parametrize("entry", [{"name": "vicon\n"}, {"namespace": "/lab\n"}])
def test_g4_trailing_newline_in_names(entry: dict) -> None:
    with pytest.raises(GraphFileError, match="invalid"):
        parse_graph({"graph": "g", "nodes": [{"node": "sim_node", **entry}]}, DIRS)


@pytest.mark.parametrize("environment", [{"A=B": "1"}, {"A": "x\0y"}, {"": "1"}])
def test_g5_environment_checked(environment: dict) -> None:
    with pytest.raises(GraphFileError, match="environment"):
        parse_graph({"graph": "g", "environment": environment,
                     "nodes": [{"node": "sim_node"}]}, DIRS)


def test_m1_stray_datagram_does_not_swallow_the_next_packets() -> None:
    vehicle = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    station = GroundStation(None, target_system=0)
    station.receive(bytes(vehicle.heartbeat_encode(2, 3, 0, 0, 0).pack(vehicle)), 0.0)
    station.receive(b"\xfd", 0.1)
    parsed = 0
    for i in range(20):
        data = bytes(vehicle.attitude_encode(i, 0.1, 0.2, 0.3, 0, 0, 0).pack(vehicle))
        parsed += sum(m.get_type() == "ATTITUDE" for m in station.receive(data, 0.2))
    assert parsed == 20


def _hovering_controller() -> tuple[PositionController, float]:
    from uav_corridor.ros.position_controller import PositionControllerConfig

    core = PositionController(PositionControllerConfig(), CorridorGeometry())
    core.update_state(State.from_arrays(0.0, (0.0, 0.0, 0.05), (0, 0, 0), (0, 0, 0, 1)))
    assert core.arm(True, 0.0).ok and core.takeoff(0.0).ok
    t = 0.0
    for _ in range(600):
        t += 0.005
        core.update_state(State.from_arrays(t, (0.0, 0.0, min(1.0, 0.05 + t)), (0, 0, 0),
                                            (0, 0, 0, 1)))
        core.tick(t)
    assert core.phase.airborne
    return core, t


def test_controller_enters_failsafe_when_odometry_stops() -> None:
    """The behaviour C1 breaks (passes today): silent odometry -> failsafe."""
    core, t = _hovering_controller()
    for _ in range(100):
        t += 0.005
        core.tick(t)
    assert core.phase is Phase.FAILSAFE


def test_c1_future_stamped_odometry_cannot_disable_the_failsafe() -> None:
    core, t = _hovering_controller()
    try:
        core.update_state(State.from_arrays(2.0**31 - 1, (0.0, 0.0, 1.0), (0, 0, 0),
                                            (0, 0, 0, 1)))
    except ValueError:
        return  # refusing the stamp is a fix too
    for _ in range(100):
        t += 0.005
        core.tick(t)
    assert core.phase is Phase.FAILSAFE
    assert np.isfinite(t)
