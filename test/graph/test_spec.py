"""Graph files: validation with clear errors, parameter files resolved, names unique."""

from __future__ import annotations

import contextlib
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_corridor.graph.spec import GraphFileError, load_graph, parse_graph
from uav_corridor.util.paths import config_dir

DIRS = (config_dir(),)


def test_parses_a_graph_and_resolves_parameter_files() -> None:
    spec = parse_graph({
        "graph": "g", "use_sim_time": True, "params_files": ["mocap_bridge.yaml"],
        "nodes": [{"node": "mocap_bridge", "name": "vicon", "namespace": "/lab",
                   "parameters": {"port": 5}, "remappings": {"a": "b"},
                   "restart": "on-failure"}]}, DIRS)
    (entry,) = spec.nodes
    assert spec.use_sim_time and entry.name == "vicon" and entry.namespace == "/lab"
    assert entry.params_files == ((config_dir() / "mocap_bridge.yaml").resolve(),)
    assert entry.parameters == {"port": 5} and entry.restart == "on-failure"


@pytest.mark.parametrize("data, match", [
    ([], "must be a mapping"),
    ({"nodes": [{"node": "sim_node"}]}, "'graph'"),
    ({"graph": "g", "nodes": []}, "non-empty list"),
    ({"graph": "g", "nodes": [{"node": "nope"}]}, "unknown node 'nope'"),
    ({"graph": "g", "nodes": [{"name": "x"}]}, "'node'"),
    ({"graph": "g", "nodes": [{"node": "sim_node", "colour": 1}]}, "unknown keys"),
    ({"graph": "g", "nodes": [{"node": "sim_node", "name": "a b"}]}, "invalid node name"),
    ({"graph": "g", "nodes": [{"node": "sim_node", "namespace": "x//"}]}, "invalid namespace"),
    ({"graph": "g", "nodes": [{"node": "sim_node", "restart": "often"}]}, "restart must be"),
    ({"graph": "g", "nodes": [{"node": "sim_node", "params_files": ["missing.yaml"]}]},
     "not found"),
    ({"graph": "g", "nodes": [{"node": "sim_node"}, {"node": "sim_node"}]}, "unique"),
    ({"graph": "g", "nodes": [{"node": "sim_node", "remappings": ["a"]}]}, "mapping"),
    ({"graph": "g", "use_sim_time": "yes", "nodes": [{"node": "sim_node"}]}, "true or false"),
])
def test_invalid_graphs_are_rejected_with_a_reason(data: object, match: str) -> None:
    with pytest.raises(GraphFileError, match=match):
        parse_graph(data, DIRS)


def test_load_graph_reports_unreadable_and_invalid_yaml(tmp_path: Path) -> None:
    with pytest.raises(GraphFileError, match="cannot read"):
        load_graph(tmp_path / "none.yaml", config_dir())
    bad = tmp_path / "bad.yaml"
    bad.write_text("graph: [unclosed\n")
    with pytest.raises(GraphFileError, match="not valid YAML"):
        load_graph(bad, config_dir())


def test_every_shipped_graph_file_loads() -> None:
    for path in sorted((config_dir() / "graphs").glob("*.yaml")):
        assert load_graph(path, config_dir()).nodes, path


yaml_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.text(max_size=8),
    lambda children: st.lists(children, max_size=3) | st.dictionaries(
        st.sampled_from(["graph", "nodes", "node", "name", "params_files", "restart",
                         "parameters", "x"]), children, max_size=4), max_leaves=12)


@settings(max_examples=300, deadline=None)
@given(yaml_values)
def test_loader_never_fails_other_than_cleanly(data: object) -> None:
    with contextlib.suppress(GraphFileError):
        parse_graph(data, DIRS)


@settings(max_examples=100, deadline=None)
@given(st.text(max_size=200))
def test_arbitrary_text_files_fail_cleanly(text: str) -> None:
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        return
    with contextlib.suppress(GraphFileError):
        parse_graph(data, DIRS)


def test_containers_group_nodes_and_keep_their_settings() -> None:
    spec = parse_graph({"graph": "g", "nodes": [
        {"node": "mocap_bridge", "container": "control"},
        {"node": "radio_bridge", "container": "control", "restart": "on-failure"},
        {"node": "sim_node"}],
        "containers": {"control": {"restart": "never", "share_clock": False}}}, DIRS)
    assert [n.name for n in spec.container_members("control")] == ["mocap_bridge",
                                                                    "radio_bridge"]
    assert spec.container_members("control")[1].restart == "on-failure"
    assert spec.containers["control"].restart == "never"
    assert not spec.containers["control"].share_clock
    implicit = parse_graph({"graph": "g", "nodes": [{"node": "sim_node", "container": "c"}]},
                           DIRS)
    assert implicit.containers["c"].restart == "on-failure"
    assert implicit.containers["c"].share_clock


@pytest.mark.parametrize("data, match", [
    ({"graph": "g", "nodes": [{"node": "sim_node", "container": "a b"}]},
     "invalid container name"),
    ({"graph": "g", "nodes": [{"node": "sim_node"}], "containers": {"c": {}}}, "has no nodes"),
    ({"graph": "g", "nodes": [{"node": "sim_node", "container": "c"}],
      "containers": {"c": {"colour": 1}}}, "unknown keys"),
    ({"graph": "g", "nodes": [{"node": "sim_node", "container": "c"}],
      "containers": {"c": {"restart": "often"}}}, "restart must be"),
    ({"graph": "g", "nodes": [{"node": "sim_node", "container": "c"}],
      "containers": {"c": {"share_clock": "yes"}}}, "share_clock"),
    ({"graph": "g", "nodes": [{"node": "sim_node", "container": "sim_node"}]},
     "differ from node names"),
])
def test_invalid_containers_are_rejected_with_a_reason(data: object, match: str) -> None:
    with pytest.raises(GraphFileError, match=match):
        parse_graph(data, DIRS)
