"""The EuRoC MAV dataset's mocap CSVs: raw Vicon poses and the ground-truth state.

Format (shared/data/mocap/README.md): one '#' header line, comma separated, timestamps in
integer nanoseconds (Unix epoch), positions in m, quaternions Hamilton **w first**
(`q_RS_w, q_RS_x, q_RS_y, q_RS_z`), R = the Vicon room frame (z up: our world). In
`vicon0` S is the Vicon marker body; in `state_groundtruth_estimate0` S is the IMU body B,
with the velocity v_RS_R in m/s in R. `sensor.yaml` holds T_BS (marker body -> body) as a
4x4 row-major matrix. Timestamps are kept as int64 ns and also given as float seconds
relative to nothing (Unix seconds: float64 keeps ~0.2 us there).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from uav_corridor.common.measurements import PoseMeasurement
from uav_corridor.util.paths import require_shared_data

#: the sequence in shared/data/mocap
SEQUENCE = "euroc_V2_03_difficult"


class EurocFormatError(ValueError):
    """A file that is not a EuRoC mocap CSV / sensor.yaml of the expected layout."""


@dataclass(frozen=True)
class PoseSeries:
    """Poses at stamps: t_ns (N,) int64, position_m (N, 3), orientation_xyzw (N, 4) unit."""

    t_ns: np.ndarray
    position_m: np.ndarray
    orientation_xyzw: np.ndarray

    @property
    def t_s(self) -> np.ndarray:
        return self.t_ns * 1e-9

    def __len__(self) -> int:
        return int(self.t_ns.size)

    def measurements(self) -> list[PoseMeasurement]:
        return [PoseMeasurement(float(t), p, q) for t, p, q in
                zip(self.t_s, self.position_m, self.orientation_xyzw, strict=True)]

    def slice_s(self, start_s: float, duration_s: float) -> PoseSeries:
        """The samples from start_s to start_s + duration_s after the first one."""
        t = (self.t_ns - self.t_ns[0]) * 1e-9
        keep = (t >= start_s) & (t < start_s + duration_s)
        return PoseSeries(self.t_ns[keep], self.position_m[keep], self.orientation_xyzw[keep])


@dataclass(frozen=True)
class GroundTruth(PoseSeries):
    """The ground-truth state: also the world-frame velocity (N, 3) in m/s."""

    velocity_m_s: np.ndarray

    def every(self, n: int) -> GroundTruth:
        """Every n-th sample (n = 2 turns the 200 Hz ground truth into 100 Hz)."""
        return GroundTruth(self.t_ns[::n], self.position_m[::n], self.orientation_xyzw[::n],
                           self.velocity_m_s[::n])


def _read_csv(path: Path, min_columns: int) -> tuple[np.ndarray, np.ndarray]:
    """int64 timestamps (N,) and float values (N, columns-1) of a EuRoC CSV."""
    path = Path(path)
    try:
        header = path.open().readline()
    except OSError as exc:
        raise EurocFormatError(f"cannot read {path}: {exc.strerror}") from None
    if not header.startswith("#timestamp"):
        raise EurocFormatError(f"{path}: expected a '#timestamp,...' header, got {header[:40]!r}")
    try:
        stamps = np.loadtxt(path, delimiter=",", comments="#", usecols=0, dtype=np.int64,
                            ndmin=1)
        values = np.loadtxt(path, delimiter=",", comments="#", dtype=float, ndmin=2)[:, 1:]
    except ValueError as exc:
        raise EurocFormatError(f"{path}: {exc}") from None
    if values.shape[1] + 1 < min_columns or stamps.size == 0:
        raise EurocFormatError(f"{path}: {values.shape[1] + 1} columns, expected "
                               f">= {min_columns} and at least one row")
    if np.any(np.diff(stamps) <= 0):
        raise EurocFormatError(f"{path}: timestamps are not strictly increasing")
    if not np.all(np.isfinite(values)):
        raise EurocFormatError(f"{path}: non-finite values")
    return stamps, values


def _quat_xyzw(wxyz: np.ndarray) -> np.ndarray:
    q = wxyz[:, [1, 2, 3, 0]]
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def load_vicon(path: str | Path) -> PoseSeries:
    """vicon0/data.csv: the raw Vicon poses of the marker body (100 Hz)."""
    stamps, values = _read_csv(Path(path), 8)
    return PoseSeries(stamps, values[:, 0:3], _quat_xyzw(values[:, 3:7]))


def load_groundtruth(path: str | Path) -> GroundTruth:
    """state_groundtruth_estimate0/data.csv: the IMU body's pose and velocity (200 Hz)."""
    stamps, values = _read_csv(Path(path), 11)
    return GroundTruth(stamps, values[:, 0:3], _quat_xyzw(values[:, 3:7]), values[:, 7:10])


def load_t_bs(path: str | Path) -> np.ndarray:
    """T_BS (4x4) of a sensor.yaml."""
    try:
        data = yaml.safe_load(Path(path).read_text())
        t = np.array(data["T_BS"]["data"], float).reshape(4, 4)
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError) as exc:
        raise EurocFormatError(f"{path}: no 4x4 T_BS ({exc})") from None
    if not np.allclose(t[3], [0, 0, 0, 1]) or abs(np.linalg.det(t[:3, :3]) - 1) > 1e-3:
        raise EurocFormatError(f"{path}: T_BS is not a rigid transform")
    return t


def body_in_marker(t_bs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(translation_m, rotation_xyzw) of the body B in the marker frame S, i.e. T_SB.

    These are the velocity_observer's `body.translation_m` / `body.rotation_xyzw` that make
    it estimate the IMU body's motion from the marker's poses.
    """
    t_sb = np.linalg.inv(t_bs)
    rotation = Rotation.from_matrix(t_sb[:3, :3])  # re-orthonormalises the 5-digit matrix
    return t_sb[:3, 3].copy(), rotation.as_quat()


def sequence_dir(sequence: str = SEQUENCE) -> Path:
    """The sequence's folder in the shared data (DataNotFoundError when absent)."""
    return require_shared_data("mocap", sequence)


def align_clock_offset_s(vicon: PoseSeries, truth: PoseSeries, search_s: float = 0.5,
                         step_s: float = 0.001) -> float:
    """Offset d (s) that best maps ground-truth time to Vicon time (t_vicon = t_truth + d),
    by least squares on the positions (the two streams are on different clocks)."""
    tv = (vicon.t_ns - truth.t_ns[0]) * 1e-9
    tg = (truth.t_ns - truth.t_ns[0]) * 1e-9

    def cost(offset: float) -> float:
        p = np.column_stack([np.interp(tg + offset, tv, vicon.position_m[:, k])
                             for k in range(3)])
        return float(np.mean(np.sum((p - truth.position_m) ** 2, axis=1)))

    coarse = np.arange(-search_s, search_s + step_s, 10 * step_s)
    best = float(coarse[np.argmin([cost(d) for d in coarse])])
    fine = np.arange(best - 10 * step_s, best + 10 * step_s, step_s / 10)
    return float(fine[np.argmin([cost(d) for d in fine])])


def to_body(series: PoseSeries, translation_m: np.ndarray, rotation_xyzw: np.ndarray
            ) -> PoseSeries:
    """The poses of a body rigidly attached to the tracked one (at translation_m, rotated by
    rotation_xyzw in the tracked frame): what the estimator's `body` offset does per pose."""
    world_from_object = Rotation.from_quat(series.orientation_xyzw)
    position = series.position_m + world_from_object.apply(np.asarray(translation_m, float))
    orientation = (world_from_object * Rotation.from_quat(rotation_xyzw)).as_quat()
    return PoseSeries(series.t_ns, position, orientation)
