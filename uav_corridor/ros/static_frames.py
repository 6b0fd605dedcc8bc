"""The graph's fixed frames: the onboard camera's mount on base_link, as a StaticTransform.

`camera_optical_frame` (x right, y down, z forward: the frame of /camera/image_raw) sits at
`offset_m` in base_link (FLU) and looks along base_link's x axis, pitched down by `tilt_rad`:
the sim's `CameraMount`, so the transform is exactly the one the simulator renders with.
bag_recorder writes it to /tf_static in each bag and foxglove_bridge serves it
(`uav_corridor.bag.tf_static`).
"""

from __future__ import annotations

from scipy.spatial.transform import Rotation

from uav_corridor.bag.tf_static import StaticTransform
from uav_corridor.sim.camera import CameraMount
from uav_corridor.sim.config import CameraConfig

BODY_FRAME = "base_link"
CAMERA_FRAME = "camera_optical_frame"


def camera_mount(offset_m: tuple[float, ...] | None = None,
                 tilt_rad: float | None = None) -> StaticTransform:
    """base_link -> camera_optical_frame of a camera at `offset_m`, pitched down `tilt_rad`
    (the sim's defaults when not given); the quaternion has w >= 0."""
    default = CameraConfig()
    offset = tuple(float(v) for v in (default.offset_m if offset_m is None else offset_m))
    mount = CameraMount((offset[0], offset[1], offset[2]),
                        default.tilt_rad if tilt_rad is None else tilt_rad)
    q = Rotation.from_matrix(mount.body_from_optical()).as_quat()
    x, y, z, w = (float(v) for v in (-q if q[3] < 0 else q))
    return StaticTransform(BODY_FRAME, CAMERA_FRAME, (offset[0], offset[1], offset[2]),
                           (x, y, z, w))


#: the sim's default camera mount, as `parent child x y z qx qy qz qw`
DEFAULT_CAMERA_MOUNT = camera_mount().text()
