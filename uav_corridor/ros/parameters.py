"""Declare a node's parameters from its config dataclass (see uav_corridor.util.config)."""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from uav_corridor.util.config import check_ranges, defaults, flatten, is_config, param_meta

ConfigT = TypeVar("ConfigT")

_SCALAR_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}
_ARRAY_TYPES = {
    bool: ParameterType.PARAMETER_BOOL_ARRAY,
    int: ParameterType.PARAMETER_INTEGER_ARRAY,
    float: ParameterType.PARAMETER_DOUBLE_ARRAY,
    str: ParameterType.PARAMETER_STRING_ARRAY,
}


def parameter_type(annotation: Any) -> int:
    """The ROS parameter type of a config field annotation (scalars and tuple[x, ...])."""
    if annotation in _SCALAR_TYPES:
        return _SCALAR_TYPES[annotation]
    if typing.get_origin(annotation) is tuple:
        return _ARRAY_TYPES[typing.get_args(annotation)[0]]
    raise TypeError(f"unsupported parameter annotation {annotation!r}")


def descriptor(field: dataclasses.Field, ptype: int) -> ParameterDescriptor:
    meta = param_meta(field)
    text = meta["description"] + (f" [{meta['unit']}]" if meta["unit"] else "")
    if meta["choices"]:
        text += f" (one of: {', '.join(meta['choices'])})"
    desc = ParameterDescriptor( type=ptype, description=text,
                               read_only=meta["read_only"])
    lo, hi = meta["min"], meta["max"]
    if lo is not None or hi is not None:
        if ptype == ParameterType.PARAMETER_DOUBLE:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(-1e300 if lo is None else lo),
                to_value=float(1e300 if hi is None else hi), step=0.0)]
        elif ptype == ParameterType.PARAMETER_INTEGER:
            desc.integer_range = [IntegerRange(
                from_value=int(-(2**62) if lo is None else lo),
                to_value=int(2**62 if hi is None else hi), step=1)]
    return desc


def declare_config(node: Node, config_cls: type[ConfigT], prefix: str = "") -> ConfigT:
    """Declare one parameter per field, read them back, and build the (validated) config.

    Nested config dataclasses become dotted parameter groups. Raises ValueError (from the
    config's own checks) or rclpy's parameter exceptions when a value is out of range or of
    the wrong type.
    """
    hints = typing.get_type_hints(config_cls)
    values: dict[str, Any] = {}
    for field in dataclasses.fields(config_cls):
        name = f"{prefix}{field.name}"
        if is_config(hints[field.name]):
            values[field.name] = declare_config(node, hints[field.name], f"{name}.")
            continue
        ptype = parameter_type(hints[field.name])
        default = field.default
        if isinstance(default, tuple) and not default:
            # rclpy types an empty list as BYTE_ARRAY: declare by type, unset means empty.
            node.declare_parameter(name, Parameter.Type(ptype), descriptor(field, ptype))
            param = node.get_parameter_or(name, None)
            value = () if param is None or param.value is None else param.value
        else:
            node.declare_parameter(name, list(default) if isinstance(default, tuple)
                                   else default, descriptor(field, ptype))
            value = node.get_parameter(name).value
        values[field.name] = tuple(value) if isinstance(value, (list, tuple)) else value
    config = config_cls(**values)
    if not prefix:
        check_ranges(config)
    return config


def field_types(config_cls: type, prefix: str = "") -> dict[str, int]:
    """Dotted parameter name -> ROS parameter type for every field of a config tree."""
    hints = typing.get_type_hints(config_cls)
    out: dict[str, int] = {}
    for field in dataclasses.fields(config_cls):
        name = f"{prefix}{field.name}"
        if is_config(hints[field.name]):
            out.update(field_types(hints[field.name], f"{name}."))
        else:
            out[name] = parameter_type(hints[field.name])
    return out


def _field_defaults(config_cls: type, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in defaults(config_cls).items():
        out.update(flatten({key: value}, prefix))
    return out


def typed_parameters(config_cls: type, values: dict[str, Any]) -> list[Parameter]:
    """Dotted name -> value pairs as Parameters typed like the config's fields (ints given for
    float fields become floats). Unknown names raise KeyError.

    rclpy re-types parameter overrides from their value, which turns an empty list into a
    BYTE_ARRAY; so an empty list is left out when it is the field's default anyway, and
    rejected otherwise (pass it with --ros-args / a params file, where rcl types it).
    """
    types = field_types(config_cls)
    field_defaults = _field_defaults(config_cls)
    params = []
    for name, value in values.items():
        ptype = Parameter.Type(types[name])
        if isinstance(value, (list, tuple)) and not value:
            if field_defaults[name]:
                raise ValueError(f"cannot override {name} with an empty list in-process")
            continue
        if ptype == Parameter.Type.DOUBLE:
            value = float(value)
        elif ptype == Parameter.Type.DOUBLE_ARRAY:
            value = [float(v) for v in value]
        elif isinstance(value, tuple):
            value = list(value)
        params.append(Parameter(name, ptype, value))
    return params


def parameter_overrides(values: dict[str, Any]) -> list[Parameter]:
    """`parameter_overrides=` for a node from plain values; empty lists are left out (rclpy
    cannot type an empty list), so the node keeps its default for them."""
    return [Parameter(name, value=value) for name, value in values.items()
            if value != [] and value != ()]
