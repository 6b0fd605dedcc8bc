"""camera_info URLs as ROS camera drivers take them: `file://PATH`, `package://PKG/PATH`, PATH."""

from __future__ import annotations

from pathlib import Path

from uav_corridor.common.camera_model import CameraInfoError, CameraModel
from uav_corridor.util.paths import PACKAGE, share_dir

PACKAGE_SCHEME = "package://"


def resolve_camera_info_url(url: str) -> Path:
    """The file a camera_info URL names; raises CameraInfoError for other schemes/packages."""
    text = url.strip()
    if not text:
        raise CameraInfoError("empty camera_info_url")
    if text.startswith(PACKAGE_SCHEME):
        package, _, rest = text[len(PACKAGE_SCHEME):].partition("/")
        if not rest:
            raise CameraInfoError(f"camera_info_url '{url}' names no file in the package")
        return _package_share(package) / rest
    if text.startswith("file://"):
        return Path(text[len("file://"):]).expanduser()
    if "://" in text:
        raise CameraInfoError(f"unsupported camera_info URL scheme: {url}")
    return Path(text).expanduser()


def _package_share(package: str) -> Path:
    if package == PACKAGE:
        return share_dir()
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
    except ImportError:  # pragma: no cover - ament_index is part of the ROS install
        raise CameraInfoError(f"cannot resolve package '{package}' (no ament index)") from None
    try:
        return Path(get_package_share_directory(package))
    except (PackageNotFoundError, OSError):  # OSError: no AMENT_PREFIX_PATH at all
        raise CameraInfoError(f"camera_info_url names unknown package '{package}'") from None


def load_camera_info(url: str) -> CameraModel:
    """The camera model of a camera_info YAML named by a URL or path."""
    return CameraModel.load(resolve_camera_info_url(url))
