"""Graph files: which nodes to start, with which parameter files, parameters and remappings.

```yaml
graph: corridor_flight
use_sim_time: true              # given to every node
params_files: [corridor.yaml]   # applied to every node (relative to config/)
environment: {RCUTILS_COLORIZED_OUTPUT: "0"}
nodes:
  - node: sim_node              # the executable (uav-corridor nodes)
    name: sim                   # optional ROS node name (default: the executable name)
    namespace: /lab             # optional
    params_files: [sim_node.yaml]
    parameters: {real_time_factor: 1.0}
    remappings: {camera/image_raw: sim/camera/image_raw}
    restart: on-failure         # never (default) | on-failure | always
    max_restarts: 3
    required: true              # the graph fails when this node ends for good
```
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from uav_corridor.nodes import UnknownNodeError, find_node

RESTART_POLICIES = ("never", "on-failure", "always")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_NAMESPACE = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]*)*/?")
_ENV_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_NODE_KEYS = {"node", "name", "namespace", "params_files", "parameters", "remappings",
              "restart", "max_restarts", "required"}
_GRAPH_KEYS = {"graph", "use_sim_time", "params_files", "environment", "nodes"}


class GraphFileError(ValueError):
    """A graph file that cannot be run, with where and why."""


@dataclass(frozen=True)
class NodeEntry:
    executable: str
    name: str
    namespace: str = ""
    params_files: tuple[Path, ...] = ()
    parameters: dict[str, Any] = field(default_factory=dict)
    remappings: dict[str, str] = field(default_factory=dict)
    restart: str = "never"
    max_restarts: int = 3
    required: bool = True


@dataclass(frozen=True)
class GraphSpec:
    name: str
    nodes: tuple[NodeEntry, ...]
    use_sim_time: bool = False
    environment: dict[str, str] = field(default_factory=dict)
    source: Path | None = None


def _resolve(path_text: Any, where: str, search_dirs: tuple[Path, ...]) -> Path:
    if not isinstance(path_text, str) or not path_text:
        raise GraphFileError(f"{where}: a parameter file must be a non-empty string")
    path = Path(path_text).expanduser()
    candidates = [path] if path.is_absolute() else [d / path for d in search_dirs]
    for candidate in candidates:
        if candidate.is_file():
            return candidate.resolve()
    raise GraphFileError(f"{where}: parameter file {path_text!r} not found "
                         f"(looked in {', '.join(str(d) for d in search_dirs)})")


def _mapping(value: Any, where: str, what: str) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise GraphFileError(f"{where}: {what} must be a mapping")
    return value


def _files(value: Any, where: str, search_dirs: tuple[Path, ...]) -> tuple[Path, ...]:
    if value is None:
        return ()
    if not isinstance(value, list):
        raise GraphFileError(f"{where}: params_files must be a list")
    return tuple(_resolve(v, where, search_dirs) for v in value)


def _node(raw: Any, index: int, search_dirs: tuple[Path, ...]) -> NodeEntry:
    where = f"nodes[{index}]"
    if not isinstance(raw, dict):
        raise GraphFileError(f"{where}: must be a mapping with at least 'node'")
    unknown = set(raw) - _NODE_KEYS
    if unknown:
        raise GraphFileError(f"{where}: unknown keys {sorted(map(str, unknown))}")
    executable = raw.get("node")
    if not isinstance(executable, str):
        raise GraphFileError(f"{where}: 'node' (the executable name) is required")
    try:
        find_node(executable)
    except UnknownNodeError as exc:
        raise GraphFileError(f"{where}: {exc}") from None
    name = raw.get("name", executable)
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise GraphFileError(f"{where}: invalid node name {name!r}")
    namespace = raw.get("namespace", "") or ""
    if not isinstance(namespace, str) or not _NAMESPACE.fullmatch(namespace):
        raise GraphFileError(f"{where}: invalid namespace {namespace!r}")
    restart = raw.get("restart", "never")
    if restart not in RESTART_POLICIES:
        raise GraphFileError(f"{where}: restart must be one of {list(RESTART_POLICIES)}")
    max_restarts = raw.get("max_restarts", 3)
    if not isinstance(max_restarts, int) or isinstance(max_restarts, bool) or max_restarts < 0:
        raise GraphFileError(f"{where}: max_restarts must be a non-negative integer")
    required = raw.get("required", True)
    if not isinstance(required, bool):
        raise GraphFileError(f"{where}: required must be true or false")
    remappings = _mapping(raw.get("remappings"), where, "remappings")
    if not all(isinstance(k, str) and isinstance(v, str) and k and v
               for k, v in remappings.items()):
        raise GraphFileError(f"{where}: remappings must map names to names")
    parameters = _mapping(raw.get("parameters"), where, "parameters")
    if not all(isinstance(k, str) and k for k in parameters):
        raise GraphFileError(f"{where}: parameter names must be strings")
    return NodeEntry(executable, name, namespace, _files(raw.get("params_files"), where,
                                                         search_dirs),
                     dict(parameters), dict(remappings), restart, max_restarts, required)


def parse_graph(data: Any, search_dirs: tuple[Path, ...], source: Path | None = None
                ) -> GraphSpec:
    """Validate a loaded graph mapping; relative parameter files are looked up in
    `search_dirs` in order."""
    if not isinstance(data, dict):
        raise GraphFileError("a graph file must be a mapping with 'graph' and 'nodes'")
    unknown = set(data) - _GRAPH_KEYS
    if unknown:
        raise GraphFileError(f"unknown top-level keys {sorted(map(str, unknown))}")
    name = data.get("graph")
    if not isinstance(name, str) or not name:
        raise GraphFileError("'graph' (the graph's name) is required")
    raw_nodes = data.get("nodes")
    if not isinstance(raw_nodes, list) or not raw_nodes:
        raise GraphFileError("'nodes' must be a non-empty list")
    use_sim_time = data.get("use_sim_time", False)
    if not isinstance(use_sim_time, bool):
        raise GraphFileError("use_sim_time must be true or false")
    shared = _files(data.get("params_files"), "params_files", search_dirs)
    environment = _mapping(data.get("environment"), "environment", "environment")
    for key, value in environment.items():
        if not isinstance(key, str) or not _ENV_NAME.fullmatch(key):
            raise GraphFileError(f"environment: invalid variable name {key!r}")
        if not isinstance(value, (str, int, float, bool)) or "\0" in str(value):
            raise GraphFileError(f"environment: invalid value for {key}")
    nodes = []
    for index, raw in enumerate(raw_nodes):
        entry = _node(raw, index, search_dirs)
        nodes.append(NodeEntry(entry.executable, entry.name, entry.namespace,
                               shared + entry.params_files, entry.parameters, entry.remappings,
                               entry.restart, entry.max_restarts, entry.required))
    full_names = [f"{n.namespace.rstrip('/')}/{n.name}" for n in nodes]
    duplicates = sorted({n for n in full_names if full_names.count(n) > 1})
    if duplicates:
        raise GraphFileError(f"node names must be unique, repeated: {duplicates}")
    return GraphSpec(name, tuple(nodes), use_sim_time,
                     {str(k): str(v) for k, v in environment.items()}, source)


def load_graph(path: str | Path, config_dir: Path) -> GraphSpec:
    """Read a graph file; parameter files are relative to the graph file's directory, then
    to the package's config directory."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise GraphFileError(f"cannot read graph file {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise GraphFileError(f"graph file {path} is not UTF-8 text") from None
    except yaml.YAMLError as exc:
        raise GraphFileError(f"graph file {path} is not valid YAML: {exc}") from None
    except RecursionError:
        raise GraphFileError(f"graph file {path} is nested too deeply") from None
    return parse_graph(data, (path.parent.resolve(), config_dir), path)
