"""The import rule of the package's layers (docs/DEVELOPING.md, "Layers").

Each sub-package may import only the sub-packages listed for it in ALLOWED, the graph of
sub-package imports has no cycle, and only `ros/` and `tools/` import rclpy or a message
package (one named exception: the bag layer's CDR serialization). The checker reads every
import statement with `ast`, including imports inside functions, so a lazy import counts
like any other. `test_a_deliberate_upward_import_is_caught` shows that it fails.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

PACKAGE_DIR = Path(__file__).resolve().parent.parent / "uav_corridor"

#: The core: libraries of numbers, arrays and dataclasses, no ROS. Bottom to top.
CORE = ("util", "common", "protocols", "vision", "camera", "estimation", "control", "mocap",
        "bag", "graph", "sim")
#: The node registry `uav_corridor/nodes.py`: names and module paths only, imports nothing.
REGISTRY = "nodes"
_BELOW_ROS = {*CORE, "mission", "faults", REGISTRY}

#: What each sub-package (or top-level module) may import from the package.
ALLOWED: dict[str, set[str]] = {
    "util": set(),
    "common": {"util"},
    "protocols": {"util", "common"},
    "vision": {"util", "common"},
    "camera": {"util", "common", "vision"},
    "estimation": {"util", "common"},
    "control": {"util", "common", "protocols"},
    "mocap": {"util", "common", "protocols"},
    "bag": {"util", "common"},
    "graph": {"util", "common", REGISTRY},
    "sim": {"util", "common", "protocols", "camera"},
    REGISTRY: set(),
    "mission": {*CORE},
    "faults": {*CORE, "mission"},
    "ros": _BELOW_ROS,
    "tools": {*_BELOW_ROS, "ros"},
    "cli": {*_BELOW_ROS, "ros", "tools"},
    "__main__": {"cli"},
    "__init__": set(),
}

#: Top-level import names that mean "ROS": rclpy and the message/interface packages.
ROS_MODULES = ("rclpy", "rosidl_runtime_py", "rosidl_parser", "rosgraph_msgs",
               "builtin_interfaces", "std_srvs", "rcl_interfaces", "lifecycle_msgs")
ROS_SUFFIXES = ("_msgs", "_srvs", "_interfaces")
#: Where rclpy and messages may be imported.
ROS_LAYERS = {"ros", "tools"}
#: The one exception: bag serialization (CDR bytes <-> message objects) behind one module.
SERIALIZATION_EXCEPTION = "bag/serialization.py"


@dataclass(frozen=True)
class Import:
    source: str  # path relative to the package directory, e.g. "vision/estimator.py"
    line: int
    module: str  # the imported module, e.g. "uav_corridor.ros.topics" or "rclpy.node"

    @property
    def layer(self) -> str:
        return layer_of(self.source)

    def __str__(self) -> str:
        return f"uav_corridor/{self.source}:{self.line} imports {self.module}"


def layer_of(relative_path: str) -> str:
    parts = Path(relative_path).parts
    return parts[0] if len(parts) > 1 else Path(parts[0]).stem


def imports(package_dir: Path) -> Iterator[Import]:
    """Every absolute import in the package (relative imports are not used here)."""
    for path in sorted(package_dir.rglob("*.py")):
        source = path.relative_to(package_dir).as_posix()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    yield Import(source, node.lineno, alias.name)
            elif isinstance(node, ast.ImportFrom) and node.module:
                if node.level:
                    raise AssertionError(f"{source}:{node.lineno}: relative import")
                if node.module == "uav_corridor":  # from uav_corridor import x
                    for alias in node.names:
                        yield Import(source, node.lineno, f"uav_corridor.{alias.name}")
                else:
                    yield Import(source, node.lineno, node.module)


def target_layer(module: str) -> str | None:
    """The package layer an import reaches, or None for a module outside the package."""
    parts = module.split(".")
    if parts[0] != "uav_corridor" or len(parts) == 1 or parts[1].startswith("__"):
        return None  # outside the package, or the package root (__version__)
    return parts[1]


def is_ros(module: str) -> bool:
    top = module.split(".")[0]
    return top in ROS_MODULES or top.endswith(ROS_SUFFIXES)


def violations(package_dir: Path) -> list[str]:
    """Every import that breaks the layer rule, as one line each."""
    found: list[str] = []
    for imp in imports(package_dir):
        layer, target = imp.layer, target_layer(imp.module)
        if layer not in ALLOWED:
            found.append(f"{imp}: layer {layer!r} is not in ALLOWED")
        elif target is not None and target != layer and target not in ALLOWED[layer]:
            found.append(f"{imp}: {layer} may not import {target}")
        if is_ros(imp.module) and layer not in ROS_LAYERS \
                and imp.source != SERIALIZATION_EXCEPTION:
            found.append(f"{imp}: only ros/ and tools/ import rclpy or messages")
    return found


def cycles(package_dir: Path) -> list[list[str]]:
    """Cycles in the graph of imports between layers (each as a closed path)."""
    edges: dict[str, set[str]] = {}
    for imp in imports(package_dir):
        target = target_layer(imp.module)
        if target is not None and target != imp.layer:
            edges.setdefault(imp.layer, set()).add(target)
    found: list[list[str]] = []
    state: dict[str, int] = {}  # 1 on the stack, 2 done

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                found.append([*stack[stack.index(nxt):], nxt])
            elif nxt not in state:
                visit(nxt, [*stack, nxt])
        state[node] = 2

    for start in sorted(edges):
        if start not in state:
            visit(start, [start])
    return found


def test_every_import_follows_the_layer_rule() -> None:
    found = violations(PACKAGE_DIR)
    assert not found, "\n".join(found)


def test_no_cycle_between_sub_packages() -> None:
    assert cycles(PACKAGE_DIR) == []


def test_every_layer_is_listed() -> None:
    layers = {layer_of(p.relative_to(PACKAGE_DIR).as_posix())
              for p in PACKAGE_DIR.rglob("*.py")}
    assert layers <= set(ALLOWED), sorted(layers - set(ALLOWED))


def test_the_table_itself_has_no_cycle() -> None:
    seen: dict[str, int] = {}

    def visit(layer: str) -> None:
        seen[layer] = 1
        for below in ALLOWED[layer]:
            assert seen.get(below) != 1, f"ALLOWED has a cycle through {layer} -> {below}"
            if below not in seen:
                visit(below)
        seen[layer] = 2

    for layer in ALLOWED:
        if layer not in seen:
            visit(layer)


def test_the_serialization_exception_exists_and_is_the_only_one() -> None:
    assert (PACKAGE_DIR / SERIALIZATION_EXCEPTION).is_file()
    ros_users = {imp.source for imp in imports(PACKAGE_DIR)
                 if is_ros(imp.module) and imp.layer not in ROS_LAYERS}
    assert ros_users == {SERIALIZATION_EXCEPTION}


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return tmp_path


@pytest.mark.parametrize(("files", "expected"), [
    ({"vision/bad.py": "from uav_corridor.ros import topics\n"}, "vision may not import ros"),
    ({"vision/bad.py": "def f():\n    import uav_corridor.tools.bench\n"},
     "vision may not import tools"),
    ({"control/bad.py": "from uav_corridor import sim\n"}, "control may not import sim"),
    ({"estimation/bad.py": "import rclpy\n"}, "only ros/ and tools/ import rclpy"),
    ({"mission/bad.py": "from geometry_msgs.msg import Pose\n"},
     "only ros/ and tools/ import rclpy"),
    ({"util/bad.py": "from uav_corridor.common.constants import GRAVITY_M_S2\n"},
     "util may not import common"),
])
def test_a_deliberate_upward_import_is_caught(tmp_path: Path, files: dict[str, str],
                                              expected: str) -> None:
    found = violations(_package(tmp_path, files))
    assert any(expected in line for line in found), found


def test_a_cycle_is_caught(tmp_path: Path) -> None:
    package = _package(tmp_path, {"protocols/a.py": "from uav_corridor.control import x\n",
                                  "control/b.py": "from uav_corridor.protocols import y\n"})
    assert cycles(package) == [["control", "protocols", "control"]]


def test_allowed_imports_pass(tmp_path: Path) -> None:
    package = _package(tmp_path, {"vision/ok.py": "from uav_corridor.common import camera_model\n",
                                  "ros/ok.py": "import rclpy\nfrom uav_corridor import vision\n",
                                  "tools/ok.py": "from uav_corridor.ros import topics\n"})
    assert violations(package) == []
    assert cycles(package) == []
