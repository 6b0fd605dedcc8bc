"""The package is a well-formed ament_python package whose metadata matches the code."""

from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest
import yaml

from uav_corridor.nodes import NODES

ROOT = Path(__file__).resolve().parent.parent
TOP_LEVEL = {"package.xml", "setup.py", "setup.cfg", "uav_corridor", "resource", "test",
             "config", "bags", "README.md", "run", "docs", "requirements.lock"}


def test_top_level_layout() -> None:
    visible = {p.name for p in ROOT.iterdir() if not p.name.startswith(".")}
    missing = TOP_LEVEL - visible
    assert not missing, f"missing: {sorted(missing)}"
    extra = visible - TOP_LEVEL - {"build", "install", "log", "out"}
    assert not extra, f"unexpected top-level entries: {sorted(extra)}"
    assert (ROOT / "resource" / "uav_corridor").is_file()
    assert (ROOT / ".ci" / "run").is_file()


def test_ci_runs_exactly_the_readme_test_command() -> None:
    ci = (ROOT / ".ci" / "run").read_text()
    commands = [line for line in ci.splitlines() if line.strip() and not line.startswith("#")]
    assert commands == ['exec "$(dirname "$0")/../run" test']
    assert "./run test" in (ROOT / "README.md").read_text()


def _setup_py_nodes() -> tuple[str, ...]:
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "NODES":
            return tuple(ast.literal_eval(node.value))
    raise AssertionError("setup.py has no NODES tuple")


def test_console_scripts_match_the_node_registry() -> None:
    assert _setup_py_nodes() == tuple(spec.name for spec in NODES)


def test_setup_cfg_installs_executables_where_ros2_run_finds_them() -> None:
    cfg = (ROOT / "setup.cfg").read_text()
    assert "script_dir=$base/lib/uav_corridor" in cfg
    assert "install_scripts=$base/lib/uav_corridor" in cfg


def _package_xml() -> ET.Element:
    return ET.parse(ROOT / "package.xml").getroot()


def test_package_xml_is_format_3_ament_python() -> None:
    root = _package_xml()
    assert root.get("format") == "3"
    assert root.findtext("name") == "uav_corridor"
    assert root.findtext("export/build_type") == "ament_python"


def test_package_xml_declares_every_ros_package_the_code_imports() -> None:
    declared = {e.text for e in _package_xml() if e.tag in ("exec_depend", "depend")}
    imported: set[str] = set()
    pattern = re.compile(r"^\s*(?:from|import)\s+([a-z_]+)\.(?:msg|srv|action)\b", re.M)
    for path in (ROOT / "uav_corridor").rglob("*.py"):
        imported |= set(pattern.findall(path.read_text()))
    if any("import rclpy" in p.read_text() for p in (ROOT / "uav_corridor").rglob("*.py")):
        imported.add("rclpy")
    missing = imported - declared
    assert not missing, f"package.xml lacks exec_depend for {sorted(missing)}"


def test_every_node_has_its_module_and_parameter_file() -> None:
    for spec in NODES:
        module = spec.load()
        assert callable(module.main) and module.NODE and module.CONFIG, spec.name
        assert (ROOT / "config" / f"{spec.name}.yaml").is_file(), spec.name


def test_lock_file_pins_every_requirement() -> None:
    lines = [line for line in (ROOT / "requirements.lock").read_text().splitlines()
             if line.strip() and not line.startswith("#")]
    assert lines and all("==" in line for line in lines)
    names = {re.split(r"[\[=]", line)[0].lower() for line in lines}
    for required in ("ros-jazzy-rclpy", "ros-jazzy-common-interfaces",
                     "opencv-contrib-python-headless", "numpy", "filterpy", "pymavlink", "mcap",
                     "mcap-ros2-support", "pybullet"):
        assert required in names, required
    assert any(line.startswith("ros-jazzy-rclpy[fastrtps]==") for line in lines)


def _rosdep_list() -> dict[str, Any]:
    return yaml.safe_load((ROOT / "test" / "rosdep_keys.yaml").read_text())


def _third_party_imports(directory: Path) -> set[str]:
    found: set[str] = set()
    for path in directory.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            found |= {n.split(".")[0] for n in names}
    ros = set(_rosdep_list()["jazzy_packages"])
    return {m for m in found if m not in sys.stdlib_module_names and m not in ros
            and m not in ("uav_corridor", "__future__")}


def test_package_xml_keys_resolve_to_rosdep_or_jazzy_packages() -> None:
    """Every dependency is a rosdep key of rosdep/python.yaml or a Jazzy package (the
    entries copied into test/rosdep_keys.yaml), with a rule for debian or ubuntu."""
    listed = _rosdep_list()
    keys, packages = listed["python_yaml"], listed["jazzy_packages"]
    depends = [e.text or "" for e in _package_xml() if e.tag.endswith("depend")]
    unknown = [d for d in depends if d not in keys and d not in packages]
    assert not unknown, f"not rosdep keys nor Jazzy packages: {unknown}"
    for key in set(depends) & set(keys):
        rules = keys[key]
        assert {"debian", "ubuntu"} & set(rules) or "*" in rules, key


@pytest.mark.parametrize(("directory", "tags"), [
    ("uav_corridor", ("exec_depend", "depend")),
    ("test", ("exec_depend", "depend", "test_depend")),
])
def test_every_imported_third_party_module_is_declared(directory: str,
                                                       tags: tuple[str, ...]) -> None:
    """A module's rosdep key is in package.xml; a module without a key (`null`) is named in
    package.xml's comments and in the README's install notes with its pip package."""
    modules = _rosdep_list()["modules"]
    imported = _third_party_imports(ROOT / directory)
    unlisted = imported - set(modules)
    assert not unlisted, f"add to test/rosdep_keys.yaml modules: {sorted(unlisted)}"
    declared = {e.text for e in _package_xml() if e.tag in tags}
    xml_text = (ROOT / "package.xml").read_text()
    readme = (ROOT / "README.md").read_text()
    for module in sorted(imported):
        key = modules[module]
        if key is None:
            assert f"`{module}`" in xml_text and "no rosdep key" in xml_text.lower(), module
            assert "pip install" in readme and module in readme, module
        else:
            assert key in declared, f"{module} needs <{tags[0]}>{key}</{tags[0]}>"
