"""`uav-corridor faults`: listing, and one-line errors for what cannot be flown."""

from __future__ import annotations

from pathlib import Path

import pytest

from uav_corridor.cli.main import main
from uav_corridor.faults.scenarios import SCENARIOS


def run_cli(*argv: str) -> int:
    with pytest.raises(SystemExit) as exit_info:
        main(["faults", *argv])
    return int(exit_info.value.code)


def test_list_shows_every_scenario_with_its_steps(capsys: pytest.CaptureFixture) -> None:
    assert run_cli("--list") == 0
    out = capsys.readouterr().out
    for scenario in SCENARIOS.values():
        assert f"{scenario.name}: " in out
        assert all(step.describe() in out for step in scenario.steps)


@pytest.mark.parametrize("script, match", [
    ("- {target: wifi, kind: loss}", "target must be one of"),
    (": : :", "not valid YAML"),
    (b"\xff\xfe- x", "cannot read"),
])
def test_a_bad_script_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture,
                                             script: str | bytes, match: str) -> None:
    path = tmp_path / "faults.yaml"
    path.write_bytes(script if isinstance(script, bytes) else script.encode())
    assert run_cli("--script", str(path)) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("uav-corridor faults: error:") and match in err
    assert len(err.splitlines()) == 1


def test_unknown_scenarios_and_missing_scripts_are_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert run_cli("ride_thru") == 2
    assert "unknown scenarios ['ride_thru']" in capsys.readouterr().err
    assert run_cli("--script", str(tmp_path / "none.yaml")) == 2
    assert "cannot read" in capsys.readouterr().err
