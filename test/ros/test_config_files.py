"""config/<node>.yaml holds exactly every parameter of the node with its default, and the
node declares each one with a described ParameterDescriptor."""

from __future__ import annotations

import dataclasses
import importlib
from typing import Any

import pytest
import yaml

from uav_corridor.nodes import NODES
from uav_corridor.ros.testing import node_parameters
from uav_corridor.util.config import defaults, flatten, is_config, param_meta
from uav_corridor.util.net import free_port
from uav_corridor.util.paths import config_file


def _described_fields(config_cls: type, prefix: str = ""):
    import typing

    hints = typing.get_type_hints(config_cls)
    for field in dataclasses.fields(config_cls):
        if is_config(hints[field.name]):
            yield from _described_fields(hints[field.name], f"{prefix}{field.name}.")
        else:
            yield f"{prefix}{field.name}", param_meta(field)


@pytest.mark.parametrize("spec", NODES, ids=[s.name for s in NODES])
def test_yaml_holds_every_parameter_with_its_default(spec: Any) -> None:
    module = importlib.import_module(spec.module)
    data = yaml.safe_load(config_file(f"{spec.name}.yaml").read_text())
    assert list(data) == [spec.name], "one block, named after the node"
    in_yaml = flatten(data[spec.name]["ros__parameters"])
    in_code = flatten(defaults(module.CONFIG))
    assert in_yaml == in_code, f"regenerate with: uav-corridor params {spec.name} --write"


@pytest.mark.parametrize("spec", NODES, ids=[s.name for s in NODES])
def test_every_parameter_is_described(spec: Any) -> None:
    module = importlib.import_module(spec.module)
    for name, meta in _described_fields(module.CONFIG):
        assert meta["description"], f"{spec.name}: parameter {name} has no description"


@pytest.mark.parametrize("spec", NODES, ids=[s.name for s in NODES])
def test_node_declares_exactly_the_yaml_parameters(spec: Any, ros_context: Any) -> None:
    module = importlib.import_module(spec.module)
    # sockets the node opens go to free ports so that parallel runs never collide
    overrides = {name.replace(".", "__"): free_port()
                 for name, value in flatten(defaults(module.CONFIG)).items()
                 if name.split(".")[-1].endswith("port") and isinstance(value, int)}
    node = module.NODE(context=ros_context,
                       parameter_overrides=node_parameters(spec.name, **overrides))
    try:
        declared = set(node.list_parameters([], 0).names) - {
            "use_sim_time", "start_type_description_service"}
        expected = set(flatten(defaults(module.CONFIG)))
        assert declared == expected
        for name in expected:
            descriptor = node.describe_parameter(name)
            assert descriptor.description, name
    finally:
        node.destroy_node()
