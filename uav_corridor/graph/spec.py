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
    container: control          # optional: run in that container's process (below)
containers:                     # optional settings of the containers the nodes name
  control:
    restart: on-failure         # of the container's process (a crash of the whole process)
    max_restarts: 3
    share_clock: true           # one /clock subscription for the container's nodes
```

A container is one process with one rclpy context (one DDS participant) and one executor
for all its nodes, like an rclcpp component container (`uav_corridor.ros.container`). A node
in a container keeps its own name, namespace, parameters, remappings, restart policy and
`required` flag; the container restarts a node that raised out of a callback by that policy.
A node not in a container is its own process.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from uav_corridor.nodes import UnknownNodeError, find_node

RESTART_POLICIES = ("never", "on-failure", "always")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_NAMESPACE = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]*)*/?")
_ENV_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_NODE_KEYS = {"node", "name", "namespace", "params_files", "parameters", "remappings",
              "restart", "max_restarts", "required", "container"}
_CONTAINER_KEYS = {"restart", "max_restarts", "share_clock"}
_GRAPH_KEYS = {"graph", "use_sim_time", "params_files", "environment", "nodes", "containers"}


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
    container: str = ""  # the container process it runs in ("" = a process of its own)


@dataclass(frozen=True)
class ContainerEntry:
    """A container's own settings: the restart policy of its process, clock sharing."""

    name: str
    restart: str = "on-failure"
    max_restarts: int = 3
    share_clock: bool = True


@dataclass(frozen=True)
class GraphSpec:
    name: str
    nodes: tuple[NodeEntry, ...]
    use_sim_time: bool = False
    environment: dict[str, str] = field(default_factory=dict)
    source: Path | None = None
    containers: dict[str, ContainerEntry] = field(default_factory=dict)

    def container_members(self, container: str) -> tuple[NodeEntry, ...]:
        return tuple(n for n in self.nodes if n.container == container)

    def without_containers(self) -> GraphSpec:
        """The same graph with every node its own process."""
        return replace(self, nodes=tuple(replace(n, container="") for n in self.nodes),
                       containers={})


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
    restart, max_restarts = _restart_policy(raw, where, "never")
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
    container = raw.get("container", "") or ""
    if not isinstance(container, str) or (container and not _NAME.fullmatch(container)):
        raise GraphFileError(f"{where}: invalid container name {container!r}")
    return NodeEntry(executable, name, namespace, _files(raw.get("params_files"), where,
                                                         search_dirs),
                     dict(parameters), dict(remappings), restart, max_restarts, required,
                     container)


def _restart_policy(raw: dict, where: str, default: str) -> tuple[str, int]:
    restart = raw.get("restart", default)
    if restart not in RESTART_POLICIES:
        raise GraphFileError(f"{where}: restart must be one of {list(RESTART_POLICIES)}")
    max_restarts = raw.get("max_restarts", 3)
    if not isinstance(max_restarts, int) or isinstance(max_restarts, bool) or max_restarts < 0:
        raise GraphFileError(f"{where}: max_restarts must be a non-negative integer")
    return restart, max_restarts


def _containers(value: Any, nodes: list[NodeEntry]) -> dict[str, ContainerEntry]:
    """The containers the nodes name, with the settings of the `containers:` mapping."""
    raw_all = _mapping(value, "containers", "containers")
    named = {n.container for n in nodes if n.container}
    for name in raw_all:
        if name not in named:
            raise GraphFileError(f"containers: {name!r} has no nodes (give nodes "
                                 f"'container: {name}')")
    if named & {n.name for n in nodes}:
        raise GraphFileError(f"container names must differ from node names: "
                             f"{sorted(named & {n.name for n in nodes})}")
    out = {}
    for name in sorted(named):
        raw = _mapping(raw_all.get(name), f"containers.{name}", "a container's settings")
        unknown = set(raw) - _CONTAINER_KEYS
        if unknown:
            raise GraphFileError(f"containers.{name}: unknown keys {sorted(map(str, unknown))}")
        restart, max_restarts = _restart_policy(raw, f"containers.{name}", "on-failure")
        share_clock = raw.get("share_clock", True)
        if not isinstance(share_clock, bool):
            raise GraphFileError(f"containers.{name}: share_clock must be true or false")
        out[name] = ContainerEntry(name, restart, max_restarts, share_clock)
    return out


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
        nodes.append(replace(entry, params_files=shared + entry.params_files))
    full_names = [f"{n.namespace.rstrip('/')}/{n.name}" for n in nodes]
    duplicates = sorted({n for n in full_names if full_names.count(n) > 1})
    if duplicates:
        raise GraphFileError(f"node names must be unique, repeated: {duplicates}")
    containers = _containers(data.get("containers"), nodes)
    return GraphSpec(name, tuple(nodes), use_sim_time,
                     {str(k): str(v) for k, v in environment.items()}, source, containers)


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
