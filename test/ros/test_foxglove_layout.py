"""config/foxglove/corridor_demo.json: a well-formed Foxglove layout whose topics are all
ones the demo graph publishes or foxglove_bridge derives."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from uav_corridor.bag import tf_static
from uav_corridor.ros import foxglove_served, topics

LAYOUT = Path(__file__).resolve().parents[2] / "config" / "foxglove" / "corridor_demo.json"
GRAPH_TOPICS = {f"/{t}" for t in (
    topics.CAMERA_IMAGE, topics.CAMERA_INFO, topics.DEBUG_IMAGE, topics.ODOMETRY,
    topics.CONTROLLER_SETPOINT, topics.PATH, topics.PRINCIPAL_LINES, topics.SEGMENT_MARKERS,
    topics.SIM_GROUND_TRUTH, topics.CORRIDOR_OFFSET, topics.COMMAND)}
DERIVED = {foxglove_served.TRUTH_TOPIC, foxglove_served.TF_TOPIC, tf_static.TOPIC}


def _panels(node: Any) -> set[str]:
    if isinstance(node, str):
        return {node}
    return _panels(node["first"]) | _panels(node["second"])


def test_the_layout_is_well_formed() -> None:
    layout = json.loads(LAYOUT.read_text())
    assert _panels(layout["layout"]) == set(layout["configById"])
    kinds = {panel.split("!")[0] for panel in layout["configById"]}
    assert kinds == {"Image", "3D", "Plot"}
    assert layout["configById"]["3D!scene"]["followTf"] == "base_link"


def test_the_layout_reads_the_demo_topics_and_the_derived_truth() -> None:
    used = foxglove_served.layout_topics(json.loads(LAYOUT.read_text()))
    assert used - GRAPH_TOPICS - DERIVED == set()
    # camera and debug image, odometry/setpoint/markers in 3D, y_r/z_r vs truth, commands
    assert {"/camera/image_raw", "/vision/debug_image", "/state/odometry",
            "/controller/setpoint", "/vision/principal_lines", "/vision/corridor_offset",
            foxglove_served.TRUTH_TOPIC, "/cmd/attitude_thrust"} <= used
