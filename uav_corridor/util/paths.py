"""Where the package's files are: config, sample bags, and the shared real data.

From a source checkout (editable install) they are next to the package directory; from a
colcon install they are under the ament share directory.
"""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path

PACKAGE = "uav_corridor"
SOURCE_ROOT = Path(__file__).resolve().parents[2]
#: Environment variable that overrides where the shared real data is looked for.
DATA_ENV = "UAV_CORRIDOR_DATA"


class DataNotFoundError(FileNotFoundError):
    """The shared real data (../shared/data) is not on this machine."""


@cache
def share_dir() -> Path:
    """The package's share directory: the source root, or the ament share dir when installed."""
    if (SOURCE_ROOT / "package.xml").exists() and (SOURCE_ROOT / "config").is_dir():
        return SOURCE_ROOT
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(PACKAGE))


def config_dir() -> Path:
    return share_dir() / "config"


def config_file(name: str) -> Path:
    """`config/<name>` (a node's parameter file is `config/<node>.yaml`)."""
    return config_dir() / name


def bags_dir() -> Path:
    return share_dir() / "bags"


def shared_data_dir() -> Path:
    """`../shared/data` relative to the project root, or $UAV_CORRIDOR_DATA."""
    override = os.environ.get(DATA_ENV)
    if override:
        return Path(override)
    return SOURCE_ROOT.parent / "shared" / "data"


def require_shared_data(*parts: str) -> Path:
    """The path of a shared data item, or DataNotFoundError saying where it was looked for."""
    path = shared_data_dir().joinpath(*parts)
    if not path.exists():
        raise DataNotFoundError(
            f"real data not found: {path} (expected the shared data at ../shared/data "
            f"relative to the project root, or set ${DATA_ENV})"
        )
    return path
