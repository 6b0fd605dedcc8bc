"""The supervisor's loop on a real (one-node) graph: how a flight ends, ticks and events."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.graph.spec import GraphSpec, NodeEntry
from uav_corridor.ros.watch import Watch
from uav_corridor.tools.flights.supervisor import Supervisor
from uav_corridor.util.net import free_udp_port

CORRIDOR = CorridorGeometry()


def supervisor(tmp_path: Path, **kwargs: object) -> Supervisor:
    """mocap_bridge alone: the cheapest node to start; the mission never starts here."""
    graph = GraphSpec("t", (NodeEntry("mocap_bridge", "mocap_bridge", "", (),
                                      {"port": free_udp_port()}),))
    kwargs = {"wall_limit_s": 120.0, "startup_s": 60.0, **kwargs}
    return Supervisor(graph, tmp_path / "logs", CORRIDOR, **kwargs)  # type: ignore[arg-type]


def test_a_tick_ends_the_flight_and_the_nodes_are_stopped(tmp_path: Path) -> None:
    sup = supervisor(tmp_path)
    events: list[str] = []
    turns: list[float] = []

    def tick(watch: Watch, wall_s: float) -> str:
        turns.append(wall_s)
        return "enough" if "mocap_bridge" in watch.diagnostics else ""  # the node is up

    end = sup.run(tick, lambda event, _wall_s: events.append(event.kind))
    assert end.reason == "enough" and not end.failure and not end.mission_done
    assert events == []  # nothing happened to the node while it was watched
    assert turns == sorted(turns) and len(turns) >= 2
    assert end.exit_codes == {"mocap_bridge": 0}  # SIGINT: a clean rclpy shutdown
    assert sup.runner.alive() == []


def test_a_mission_that_never_starts_ends_as_a_failure(tmp_path: Path) -> None:
    end = supervisor(tmp_path, startup_s=1.0).run()
    assert end.failure == end.reason == "the mission did not start (no mission/phase)"
    assert end.wall_s >= 1.0


def test_the_wall_limit_ends_the_flight(tmp_path: Path) -> None:
    end = supervisor(tmp_path, wall_limit_s=1.0).run()
    assert end.failure.startswith("time limit of 1 s reached")


def test_a_node_that_dies_ends_the_flight_with_its_log(tmp_path: Path) -> None:
    sup = supervisor(tmp_path)
    killed: list[bool] = []

    def tick(watch: Watch, wall_s: float) -> str:
        if not killed and "mocap_bridge" in watch.diagnostics:  # up, and it has logged
            killed.append(True)
            sup.runner.kill("mocap_bridge")
        return ""

    events: list[str] = []
    end = sup.run(tick, lambda event, _wall_s: events.append(event.kind))
    assert end.failure == f"mocap_bridge exited with code {-signal.SIGKILL}"
    assert events == ["exited", "failed"]
    assert end.failed_log, "the dead node's log tail is kept"


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_interruptible_flight_stops_on_a_signal(tmp_path: Path, signum: int) -> None:
    import os

    sup = supervisor(tmp_path, interruptible=True)
    sent: list[int] = []

    def tick(watch: object, wall_s: float) -> str:
        if not sent and sup.runner.alive():
            sent.append(signum)
            os.kill(os.getpid(), signum)
        return ""

    previous = signal.getsignal(signum)
    end = sup.run(tick)
    assert end.interrupted and end.reason == "interrupted" and not end.failure
    assert signal.getsignal(signum) == previous  # handlers restored
