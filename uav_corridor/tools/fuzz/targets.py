"""The fuzz targets, one per parser of outside data (`engine.Target` each), by name.

The wire protocols are in `tools.fuzz.wire_targets`, the files in `tools.fuzz.file_targets`.
`TARGETS` names them for the tests and `uav-corridor bench fuzz`; `cases_for` scales a case
budget by each target's cost. The parsers are imported inside the targets, so listing them
is cheap.
"""

from __future__ import annotations

from collections.abc import Callable

from uav_corridor.tools.fuzz.engine import Target
from uav_corridor.tools.fuzz.file_targets import camera_info_yaml, graph_file, mcap_reader
from uav_corridor.tools.fuzz.wire_targets import (
    dsm_frame_decoder,
    dsm_receiver,
    dsm_stream_decoder,
    link_url,
    mavlink_ground_station,
    mavlink_vehicle,
    mocap_stream,
    vicon_decoder,
)

TARGETS: dict[str, Callable[[], Target]] = {
    "vicon": vicon_decoder,
    "mocap": mocap_stream,
    "dsm_frame": dsm_frame_decoder,
    "dsm_stream": dsm_stream_decoder,
    "dsm_receiver": dsm_receiver,
    "mavlink_vehicle": mavlink_vehicle,
    "mavlink_gcs": mavlink_ground_station,
    "link_url": link_url,
    "camera_info": camera_info_yaml,
    "graph": graph_file,
    "mcap": mcap_reader,
}

#: relative cost of a case per target (the bench and tests scale case counts by it)
CASE_WEIGHT: dict[str, float] = {"mcap": 0.1, "camera_info": 0.2, "graph": 0.2,
                                 "dsm_stream": 0.3, "mavlink_vehicle": 0.5, "mavlink_gcs": 0.5}


def cases_for(name: str, cases: int) -> int:
    return max(1, round(cases * CASE_WEIGHT.get(name, 1.0)))
