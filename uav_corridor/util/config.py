"""Config dataclass fields that carry their parameter description, range and unit.

Node configs are frozen dataclasses whose fields are made with `param(...)`; the ROS layer
(`uav_corridor.ros.parameters`) declares one ROS parameter per field from this metadata, and
tests compare the fields with `config/<node>.yaml` so code and config cannot drift apart.
A field whose default is itself a config dataclass (`field(default_factory=Cls)`) becomes a
group of dotted parameters (`ransac.threshold_px`), nested in the YAML.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any


def param(default: Any, description: str, *, min: float | None = None,
          max: float | None = None, choices: Sequence[str] | None = None,
          unit: str = "", read_only: bool = False) -> Any:
    """A dataclass field for a parameter: default, description, optional range and unit."""
    meta = {"description": description, "min": min, "max": max,
            "choices": tuple(choices) if choices else None, "unit": unit,
            "read_only": read_only}
    if isinstance(default, list):
        default = tuple(default)
    return dataclasses.field(default=default, metadata={"param": meta})


def param_meta(field: dataclasses.Field) -> dict[str, Any]:
    return field.metadata.get("param", {"description": "", "min": None, "max": None,
                                        "choices": None, "unit": "", "read_only": False})


def is_config(cls: object) -> bool:
    return isinstance(cls, type) and dataclasses.is_dataclass(cls)


def check_ranges(config: Any) -> None:
    """Raise ValueError when a field is outside its declared range or choices."""
    for field in dataclasses.fields(config):
        meta = param_meta(field)
        value = getattr(config, field.name)
        if dataclasses.is_dataclass(value):
            check_ranges(value)
            continue
        if meta["choices"] is not None and value not in meta["choices"]:
            raise ValueError(f"{field.name}={value!r} is not one of {list(meta['choices'])}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        if meta["min"] is not None and value < meta["min"]:
            raise ValueError(f"{field.name}={value} is below its minimum {meta['min']}")
        if meta["max"] is not None and value > meta["max"]:
            raise ValueError(f"{field.name}={value} is above its maximum {meta['max']}")


def defaults(config_cls: type) -> dict[str, Any]:
    """The default of every field as plain YAML-able values (nested configs as mappings)."""
    out: dict[str, Any] = {}
    instance = config_cls()
    for field in dataclasses.fields(config_cls):
        value = getattr(instance, field.name)
        if dataclasses.is_dataclass(value):
            out[field.name] = defaults(type(value))
        else:
            out[field.name] = list(value) if isinstance(value, tuple) else value
    return out


def flatten(params: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested parameter mappings -> dotted names, the way ROS 2 reads a params YAML."""
    out: dict[str, Any] = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def build(config_cls: type, values: dict[str, Any]) -> Any:
    """A config instance from a (nested) mapping such as a parameter file's block; missing
    fields keep their defaults, unknown keys raise ValueError."""
    import typing

    hints = typing.get_type_hints(config_cls)
    names = {f.name for f in dataclasses.fields(config_cls)}
    unknown = set(values) - names
    if unknown:
        raise ValueError(f"unknown {config_cls.__name__} fields: {sorted(unknown)}")
    kwargs: dict[str, Any] = {}
    for name, value in values.items():
        if is_config(hints[name]):
            kwargs[name] = build(hints[name], value or {})
        else:
            kwargs[name] = tuple(value) if isinstance(value, list) else value
    config = config_cls(**kwargs)
    check_ranges(config)
    return config
