"""The file that tells a container process which nodes to load (written by the graph runner,
read by `python -m uav_corridor.ros.container FILE`).

```yaml
container: control
share_clock: true
members:
  - node: mocap_bridge          # the executable (uav-corridor nodes)
    name: mocap_bridge
    args: [-r, "__node:=mocap_bridge", --params-file, /tmp/logs/mocap_bridge.params.yaml]
    restart: on-failure         # what the container does when the node raises
    max_restarts: 3
    required: true
```
`args` are the node's own ROS arguments (what follows `--ros-args` on its command line);
the container gives each node only its own (`use_global_arguments=False`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from uav_corridor.graph.spec import RESTART_POLICIES, GraphFileError


@dataclass(frozen=True)
class MemberSpec:
    executable: str
    name: str
    ros_args: tuple[str, ...] = ()
    restart: str = "never"
    max_restarts: int = 3
    required: bool = True

    def wants_restart(self, exit_code: int, restarts: int) -> bool:
        """Whether the policy restarts the node after it ended with `exit_code`."""
        policy = self.restart == "always" or (self.restart == "on-failure" and exit_code != 0)
        return policy and restarts < self.max_restarts


@dataclass(frozen=True)
class ContainerFile:
    name: str
    members: tuple[MemberSpec, ...]
    share_clock: bool = True


def write_container_file(path: Path, spec: ContainerFile) -> None:
    data = {"container": spec.name, "share_clock": spec.share_clock, "members": [
        {"node": m.executable, "name": m.name, "args": list(m.ros_args), "restart": m.restart,
         "max_restarts": m.max_restarts, "required": m.required} for m in spec.members]}
    Path(path).write_text(yaml.safe_dump(data, sort_keys=False))


def _member(raw: Any, index: int) -> MemberSpec:
    where = f"members[{index}]"
    if not isinstance(raw, dict) or not isinstance(raw.get("node"), str) or \
            not isinstance(raw.get("name", raw.get("node")), str):
        raise GraphFileError(f"{where}: a mapping with 'node' (and 'name') strings")
    args = raw.get("args", [])
    if not isinstance(args, list) or not all(isinstance(a, str) for a in args):
        raise GraphFileError(f"{where}: args must be a list of strings")
    restart = raw.get("restart", "never")
    if restart not in RESTART_POLICIES:
        raise GraphFileError(f"{where}: restart must be one of {list(RESTART_POLICIES)}")
    max_restarts, required = raw.get("max_restarts", 3), raw.get("required", True)
    if not isinstance(max_restarts, int) or isinstance(max_restarts, bool) or max_restarts < 0:
        raise GraphFileError(f"{where}: max_restarts must be a non-negative integer")
    if not isinstance(required, bool):
        raise GraphFileError(f"{where}: required must be true or false")
    return MemberSpec(raw["node"], raw.get("name", raw["node"]), tuple(args), restart,
                      max_restarts, required)


def read_container_file(path: Path) -> ContainerFile:
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise GraphFileError(f"cannot read container file {path}: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("container"), str) or \
            not isinstance(data.get("members"), list) or not data["members"]:
        raise GraphFileError(f"{path}: a mapping with 'container' and a non-empty 'members'")
    members = tuple(_member(raw, i) for i, raw in enumerate(data["members"]))
    names = [m.name for m in members]
    if len(set(names)) != len(names):
        raise GraphFileError(f"{path}: member names must be unique")
    share_clock = data.get("share_clock", True)
    if not isinstance(share_clock, bool):
        raise GraphFileError(f"{path}: share_clock must be true or false")
    return ContainerFile(data["container"], members, share_clock)
