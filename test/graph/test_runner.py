"""The graph runner: node processes with merged parameters, exit codes, restarts, stop."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import yaml

from uav_corridor.graph.runner import GraphRunner, merged_parameters
from uav_corridor.graph.spec import GraphSpec, NodeEntry, parse_graph
from uav_corridor.util.net import free_udp_port
from uav_corridor.util.paths import config_dir


def wait_for(runner: GraphRunner, kinds: set[str], timeout_s: float = 30.0) -> list:
    events: list = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not kinds <= {e.kind for e in events}:
        events += runner.poll()
        time.sleep(0.05)
    return events


def test_merged_parameters_layer_files_then_inline(tmp_path: Path) -> None:
    shared = tmp_path / "shared.yaml"
    shared.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"port": 1, "stream": {
        "latency_s": 0.5}}}, "other_node": {"ros__parameters": {"port": 99}}}))
    entry = NodeEntry("mocap_bridge", "vicon", "", (config_dir() / "mocap_bridge.yaml", shared),
                      {"stream": {"stale_timeout_s": 0.2}})
    params = merged_parameters(entry, use_sim_time=True)
    assert params["port"] == 1 and params["use_sim_time"] is True
    assert params["stream"]["latency_s"] == 0.5 and params["stream"]["stale_timeout_s"] == 0.2
    assert params["stream"]["allowed_senders"] == ["127.0.0.1"]  # from the node's own file


def test_runner_reports_exit_codes_and_restarts_by_policy(tmp_path: Path) -> None:
    spec = parse_graph({"graph": "t", "nodes": [
        {"node": "mocap_bridge", "name": "a", "parameters": {"port": free_udp_port()},
         "restart": "on-failure", "max_restarts": 1},
        {"node": "mocap_bridge", "name": "b", "parameters": {"port": free_udp_port()}},
    ]}, (config_dir(),))
    runner = GraphRunner(spec, tmp_path)
    try:
        assert [e.kind for e in runner.start()] == ["started", "started"]
        time.sleep(1.0)
        assert sorted(runner.alive()) == ["a", "b"], (tmp_path / "a.log").read_text()
        runner.kill("a")
        events = wait_for(runner, {"restarted"})
        assert ("exited", "a", -signal.SIGKILL) in [(e.kind, e.name, e.exit_code)
                                                    for e in events]
        runner.kill("b")
        events = wait_for(runner, {"failed"})
        failed = [e for e in events if e.kind == "failed"]
        assert [(e.name, e.exit_code) for e in failed] == [("b", -signal.SIGKILL)]
        assert "a" in runner.alive()
        deadline = time.monotonic() + 30  # let the restarted process finish starting up
        while (tmp_path / "a.log").read_text().count("listening") < 2 and \
                time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        codes = runner.stop()
    assert codes["a"] == 0, "a clean SIGINT shutdown exits 0"
    assert "listening for Vicon datagrams" in (tmp_path / "a.log").read_text()


def test_bad_parameters_make_the_node_exit_2(tmp_path: Path) -> None:
    spec = GraphSpec("t", (NodeEntry("mocap_bridge", "m", "", (), {"port": 0}),))
    runner = GraphRunner(spec, tmp_path)
    runner.start()
    events = wait_for(runner, {"failed"})
    runner.stop()
    assert [(e.kind, e.exit_code) for e in events][:2] == [("exited", 2), ("failed", 2)]
    assert "out of range" in (tmp_path / "m.log").read_text()


def container_graph(restart: str = "on-failure") -> GraphSpec:
    return parse_graph({"graph": "t", "nodes": [
        {"node": "mocap_bridge", "name": "a", "parameters": {"port": free_udp_port()},
         "container": "box", "restart": restart},
        {"node": "mocap_bridge", "name": "b", "parameters": {"port": free_udp_port()},
         "container": "box"},
        {"node": "mocap_bridge", "name": "alone", "parameters": {"port": free_udp_port()}},
    ], "containers": {"box": {"restart": "on-failure", "max_restarts": 1}}}, (config_dir(),))


def test_a_container_runs_its_nodes_in_one_process_and_reports_them(tmp_path: Path) -> None:
    runner = GraphRunner(container_graph(), tmp_path)
    try:
        started = runner.start()
        assert [(e.kind, e.name) for e in started] == [("started", "box"),
                                                       ("started", "alone")]
        assert "(a, b)" in started[0].detail
        deadline = time.monotonic() + 60
        while not {"a", "b"} <= set(runner.alive()) and time.monotonic() < deadline:
            runner.poll()
            time.sleep(0.05)
        assert {"box", "a", "b", "alone"} <= set(runner.alive())
        assert runner.run_of("a") is runner.run_of("b") is runner.run_of("box")
        log = (tmp_path / "box.log").read_text()
        assert log.count("listening for Vicon datagrams") == 2  # both nodes, one log
        # a node killed in its container: reported under its own name, restarted by its
        # own policy; its neighbour and the container's process live on
        pid = runner.run_of("box").proc.pid
        runner.kill("a")
        events = wait_for(runner, {"restarted"})
        assert [(e.kind, e.name, e.exit_code) for e in events
                if e.name == "a" and e.kind != "started"] == [
            ("exited", "a", -signal.SIGKILL), ("restarted", "a", -signal.SIGKILL)]
        assert runner.run_of("box").proc.pid == pid and "b" in runner.alive()
        # the container's process killed: restarted by the container's policy, nodes again
        runner.kill("box")
        events = wait_for(runner, {"restarted"})
        assert ("exited", "box", -signal.SIGKILL) in [(e.kind, e.name, e.exit_code)
                                                      for e in events]
        assert runner.run_of("box").proc.pid != pid
        deadline = time.monotonic() + 60  # its nodes come back before the stop
        while not {"a", "b"} <= set(runner.alive()) and time.monotonic() < deadline:
            runner.poll()
            time.sleep(0.05)
        assert {"a", "b"} <= set(runner.alive())
    finally:
        codes = runner.stop()
    assert codes == {"box": 0, "a": 0, "b": 0, "alone": 0}, (tmp_path / "box.log").read_text()
    assert "Traceback" not in (tmp_path / "box.log").read_text()


def test_without_containers_every_node_is_its_own_process() -> None:
    spec = container_graph().without_containers()
    assert spec.containers == {} and {n.container for n in spec.nodes} == {""}
    assert [r.name for r in GraphRunner(spec, Path("/tmp")).runs] == ["a", "b", "alone"]
