"""The demo in its composed configuration (issue 16): the graph file's containers, each one
process, one executor and one /clock subscription, fly the short corridor mission to the
same acceptance as the processes did. The flight is test/mission/test_demo.py's (fast
mode, short corridor), with mocap everywhere: the composition is what is tested here (the
graph's layout is checked from the run's logs), the vision-only flight in test_demo.py."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from uav_corridor.graph.spec import load_graph
from uav_corridor.util.paths import config_dir

ROOT = Path(__file__).resolve().parents[3]


def test_the_demo_graph_is_composed() -> None:
    spec = load_graph(config_dir() / "graphs" / "corridor_flight.yaml", config_dir())
    members = {name: {n.name for n in spec.container_members(name)} for name in spec.containers}
    assert members["control"] == {"mocap_bridge", "velocity_observer", "position_controller",
                                  "radio_bridge"}
    assert {"camera_node", "vanishing_point_node", "corridor_pose_node"} <= members["vision"]
    assert [n.name for n in spec.nodes if not n.container] == ["sim_node"]
    assert all(c.share_clock for c in spec.containers.values())


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_the_composed_demo_flies_the_short_corridor(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "uav_corridor", "demo", "--headless-fast", "--mocap-everywhere",
         "--corridor-length", "4", "--hover", "3", "--free-ports", "--quiet",
         "--duration", "300", "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=380)
    runs = list(tmp_path.iterdir())
    assert len(runs) == 1, result.stdout + result.stderr
    run, context = runs[0], f"{result.stdout}\n{result.stderr}"
    logs = run / "logs"
    # one log per process: the sim and the three containers, each node in its container
    assert {p.stem for p in logs.glob("*.log")} == {"sim_node", "control", "vision",
                                                    "station"}, context
    control = (logs / "control.log").read_text()
    for node in ("mocap_bridge", "velocity_observer", "position_controller", "radio_bridge"):
        assert f"{node}: started: in container control" in control, control[-3000:]
    assert "one /clock subscription" in control and "events executor" in control
    assert "Traceback" not in control, control[-3000:]
    assert (run / "report.json").is_file(), context
    data = json.loads((run / "report.json").read_text())
    metrics = data["metrics"]
    context += json.dumps(metrics, indent=1)
    assert metrics["contacts"] == 0, context
    assert data["complete"] and result.returncode == 0, context
    assert list((run / "flight").glob("*.mcap")), context
