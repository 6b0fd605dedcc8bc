"""Write a config dataclass as a ROS 2 parameter file, every parameter with its description.

`config/<node>.yaml` files are generated with this (`uav-corridor params NODE --write`), so
they always hold every parameter with its default.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import yaml

from uav_corridor.util.config import param_meta


def _scalar(value: Any) -> str:
    text = yaml.safe_dump(value, default_flow_style=True, width=10_000).strip()
    return text.removesuffix("\n...").removesuffix("...").strip()


def _comment(field: dataclasses.Field) -> str:
    meta = param_meta(field)
    text = meta["description"]
    if meta["unit"]:
        text += f" [{meta['unit']}]"
    if meta["choices"]:
        text += f" (one of: {', '.join(meta['choices'])})"
    elif meta["min"] is not None or meta["max"] is not None:
        lo = "-inf" if meta["min"] is None else meta["min"]
        hi = "inf" if meta["max"] is None else meta["max"]
        text += f" (range {lo} .. {hi})"
    return text


def _lines(instance: Any, indent: int) -> list[str]:
    pad = " " * indent
    out: list[str] = []
    for field in dataclasses.fields(instance):
        value = getattr(instance, field.name)
        if dataclasses.is_dataclass(value):
            out.append(f"{pad}{field.name}:")
            out.extend(_lines(value, indent + 2))
            continue
        if isinstance(value, tuple):
            value = list(value)
        out.append(f"{pad}# {_comment(field)}")
        out.append(f"{pad}{field.name}: {_scalar(value)}")
    return out


def parameter_file(node_name: str, config_cls: type, header: str = "") -> str:
    """The text of `config/<node>.yaml` for this node's config defaults."""
    lines = [f"# {line}".rstrip() for line in header.splitlines()] if header else []
    lines += [f"{node_name}:", "  ros__parameters:", *_lines(config_cls(), 4)]
    return "\n".join(lines) + "\n"
