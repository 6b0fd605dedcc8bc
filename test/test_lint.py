"""Lint as part of the suite (like ament_flake8 in ROS packages), with the settings of
`./run lint` (read from the run script, so there is one place for them)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _ruff_args() -> list[str]:
    for node in ast.walk(ast.parse((ROOT / "run").read_text())):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "RUFF_ARGS":
            return list(ast.literal_eval(node.value))
    raise AssertionError("run has no RUFF_ARGS")


def test_ruff_passes() -> None:
    result = subprocess.run([sys.executable, "-m", "ruff", "check", *_ruff_args(),
                             "--output-format", "concise", "uav_corridor", "test", "run"],
                            cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
