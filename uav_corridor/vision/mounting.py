"""The camera's mounting on the vehicle, and the vehicle's attitude from the corridor vision.

Frames: base_link FLU (x forward, y left, z up); camera optical frame (x right, y down,
z forward), at `offset_m` in base_link, looking along base_link's x axis pitched down by
`tilt_rad` (the sim's default mount: 5 cm ahead of the centre of mass, level). The corridor
frame k (x ahead along the corridor, y left, z up) is placed in the world (REP-103 ENU) by
the corridor's heading `yaw_rad` (`common.corridor.CorridorGeometry`).

The vanishing-point rotation R_c_from_k (corridor axes in the camera frame) gives the
camera's attitude in the corridor; through the mount and the corridor's heading:

    R_w_from_b = R_w_from_k  R_c_from_k^T  R_b_from_c^T,

from which yaw, pitch and roll (ZYX) follow. The camera's position in the corridor
(0, y, z) gives base_link's: p_b = p_c - R_k_from_b offset_m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_corridor.util.config import param

#: base_link <- optical frame at zero tilt: optical x = -body y, y = -body z, z = body x
BODY_FROM_OPTICAL_LEVEL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class CameraExtrinsics:
    """Where the camera sits on base_link (the default is the simulator's mount)."""

    offset_m: tuple[float, ...] = param((0.05, 0.0, 0.0), "camera position in base_link "
                                        "(FLU)", unit="m")
    tilt_rad: float = param(0.0, "camera pitch below base_link's x axis (positive looks "
                            "down)", min=-1.5, max=1.5, unit="rad")

    def __post_init__(self) -> None:
        if len(self.offset_m) != 3 or not all(math.isfinite(v) for v in self.offset_m):
            raise ValueError(f"camera offset_m needs 3 finite values, got {self.offset_m}")

    def body_from_optical(self) -> np.ndarray:
        """R_b_from_c: optical-frame vectors to base_link."""
        c, s = math.cos(self.tilt_rad), math.sin(self.tilt_rad)
        pitch_down = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        return pitch_down @ BODY_FROM_OPTICAL_LEVEL


def corridor_from_body(rotation_c_from_k: np.ndarray, mount: CameraExtrinsics) -> np.ndarray:
    """R_k_from_b: base_link's attitude in the corridor frame from the vision's R_c_from_k."""
    r_ck = np.asarray(rotation_c_from_k, float).reshape(3, 3)
    return r_ck.T @ mount.body_from_optical().T


def yaw_pitch_roll(rotation: np.ndarray) -> tuple[float, float, float]:
    """ZYX Euler angles (yaw, pitch, roll) [rad] of a rotation matrix (body -> parent)."""
    r = np.asarray(rotation, float)
    yaw = math.atan2(r[1, 0], r[0, 0])
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    roll = math.atan2(r[2, 1], r[2, 2])
    return yaw, pitch, roll


def base_link_offsets(camera_y_m: float, camera_z_m: float, r_k_from_b: np.ndarray,
                      mount: CameraExtrinsics) -> tuple[float, float]:
    """base_link's lateral and vertical position in the corridor from the camera's."""
    lever = np.asarray(r_k_from_b, float) @ np.asarray(mount.offset_m, float)
    return camera_y_m - float(lever[1]), camera_z_m - float(lever[2])
