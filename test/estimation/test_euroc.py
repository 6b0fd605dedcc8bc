"""Loading the EuRoC mocap CSVs: units, quaternion order, T_BS, and malformed files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uav_corridor.estimation import euroc
from uav_corridor.util.paths import DataNotFoundError

VICON_HEADER = ("#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],"
                "q_RS_y [],q_RS_z []\n")


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "data.csv"
    path.write_text(text)
    return path


def test_vicon_rows_are_ns_metres_and_w_first_quaternions(tmp_path: Path) -> None:
    path = write(tmp_path, VICON_HEADER + "1000000000,1.0,2.0,3.0,0.0,0.0,0.0,2.0\n"
                                          "1010000000,1.5,2.0,3.0,1.0,0.0,0.0,0.0\n")
    series = euroc.load_vicon(path)
    assert series.t_ns.dtype == np.int64
    np.testing.assert_allclose(series.t_s, [1.0, 1.01])
    np.testing.assert_array_equal(series.position_m[1], [1.5, 2.0, 3.0])
    np.testing.assert_array_equal(series.orientation_xyzw, [[0, 0, 1, 0], [0, 0, 0, 1]])
    assert series.measurements()[0].stamp_s == 1.0


@pytest.mark.parametrize(("text", "match"), [
    ("1,2,3\n", "header"),
    (VICON_HEADER + "1000,1,2,3\n", "columns"),
    (VICON_HEADER + "2000,1,2,3,1,0,0,0\n1000,1,2,3,1,0,0,0\n", "increasing"),
    (VICON_HEADER + "1000,1,nan,3,1,0,0,0\n", "non-finite"),
    (VICON_HEADER + "1000,1,x,3,1,0,0,0\n", "data.csv"),
])
def test_malformed_files_raise_a_clear_error(tmp_path: Path, text: str, match: str) -> None:
    with pytest.raises(euroc.EurocFormatError, match=match):
        euroc.load_vicon(write(tmp_path, text))


def test_missing_file_and_bad_sensor_yaml(tmp_path: Path) -> None:
    with pytest.raises(euroc.EurocFormatError, match="cannot read"):
        euroc.load_vicon(tmp_path / "absent.csv")
    bad = tmp_path / "sensor.yaml"
    bad.write_text("T_BS: {rows: 4, cols: 4, data: [1, 2, 3]}\n")
    with pytest.raises(euroc.EurocFormatError, match="T_BS"):
        euroc.load_t_bs(bad)


def test_body_in_marker_inverts_t_bs() -> None:
    t_bs = np.eye(4)
    t_bs[:3, :3] = Rotation.from_euler("xyz", [0.3, -1.0, 2.0]).as_matrix()
    t_bs[:3, 3] = [0.1, -0.2, 0.3]
    translation, rotation = euroc.body_in_marker(t_bs)
    t_sb = np.eye(4)
    t_sb[:3, :3] = Rotation.from_quat(rotation).as_matrix()
    t_sb[:3, 3] = translation
    np.testing.assert_allclose(t_bs @ t_sb, np.eye(4), atol=1e-12)


def test_clock_offset_is_recovered() -> None:
    t_ns = np.arange(0, 10_000_000_000, 10_000_000, dtype=np.int64)
    t = t_ns * 1e-9
    position = np.column_stack([np.sin(t), np.cos(0.7 * t), 0.1 * t])
    quats = np.tile([0.0, 0.0, 0.0, 1.0], (t.size, 1))
    vicon = euroc.PoseSeries(t_ns, position, quats)
    shifted = t_ns[100:900] - 123_000_000  # truth clock 0.123 s behind
    truth = euroc.PoseSeries(shifted, position[100:900], quats[100:900])
    assert euroc.align_clock_offset_s(vicon, truth) == pytest.approx(0.123, abs=2e-4)


@pytest.mark.realdata
def test_the_shared_sequence_loads_as_its_readme_describes() -> None:
    try:
        folder = euroc.sequence_dir()
    except DataNotFoundError as exc:
        pytest.skip(str(exc))
    vicon = euroc.load_vicon(folder / "vicon0" / "data.csv")
    truth = euroc.load_groundtruth(folder / "state_groundtruth_estimate0" / "data.csv")
    assert len(vicon) == 11683 and len(truth) == 22970
    assert np.median(np.diff(vicon.t_ns)) == pytest.approx(10.001e6, rel=1e-3)
    np.testing.assert_allclose(truth.position_m[0], [-1.053197, 0.428061, 1.332837])
    w_first = np.array([0.604566, 0.026558, -0.795388, 0.033950])
    np.testing.assert_allclose(truth.orientation_xyzw[0], np.roll(w_first, -1)
                               / np.linalg.norm(w_first))
    np.testing.assert_allclose(truth.velocity_m_s[0], [-0.018650, -0.010993, -0.000378])
    assert vicon.position_m[:, 2].min() > 1.0
    assert vicon.position_m[:, 2].max() < 3.1
    t_bs = euroc.load_t_bs(folder / "vicon0" / "sensor.yaml")
    np.testing.assert_allclose(t_bs[:3, 3], [0.06901, -0.02781, -0.12395])
