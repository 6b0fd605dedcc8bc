"""The `uav-corridor` command: help everywhere, one-line errors with exit code 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from uav_corridor.cli.main import COMMANDS
from uav_corridor.nodes import NODES

ROOT = Path(__file__).resolve().parents[2]


def cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "uav_corridor", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def test_help_lists_every_command() -> None:
    result = cli("--help")
    assert result.returncode == 0
    for command in COMMANDS:
        assert command.name in result.stdout


@pytest.mark.parametrize("command", [c.name for c in COMMANDS])
def test_every_subcommand_has_help(command: str) -> None:
    result = cli(command, "--help")
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("usage: uav-corridor " + command)


def test_nodes_lists_every_node_once() -> None:
    result = cli("nodes", "--names")
    assert result.returncode == 0
    assert result.stdout.split() == [spec.name for spec in NODES]


def test_run_script_dispatches_to_the_cli() -> None:
    result = subprocess.run([str(ROOT / "run"), "nodes", "--names"], cwd=ROOT,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == [spec.name for spec in NODES]


@pytest.mark.parametrize("args, message", [
    (("run", "no_such_node"), "unknown node 'no_such_node'"),
    (("params", "no_such_node"), "unknown node 'no_such_node'"),
    (("no_such_command",), "invalid choice"),
    (("run",), "required"),
])
def test_user_errors_are_one_line_with_exit_code_2(args: tuple[str, ...], message: str) -> None:
    result = cli(*args)
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr


def test_bad_ros_arguments_exit_2_without_traceback() -> None:
    result = cli("run", "mocap_bridge", "--ros-args", "-p", "port:=not_a_port")
    assert result.returncode == 2, result.stderr
    assert "mocap_bridge: error:" in result.stderr
    assert "Traceback" not in result.stderr


def test_out_of_range_parameter_exits_2() -> None:
    result = cli("run", "mocap_bridge", "--ros-args", "-p", "port:=70000")
    assert result.returncode == 2
    assert "out of range" in result.stderr


def test_params_prints_the_node_parameter_file() -> None:
    result = cli("params", "mocap_bridge")
    assert result.returncode == 0
    assert (ROOT / "config" / "mocap_bridge.yaml").read_text() == result.stdout
