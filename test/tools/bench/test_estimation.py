"""`uav-corridor bench estimation` runs and prints a figure per estimator (no timing asserted)."""

from __future__ import annotations

import re

import pytest

from uav_corridor.cli.main import main


def test_bench_prints_medians_and_p99_for_every_estimator(
        capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["bench", "estimation", "--packets", "300", "--seconds", "0"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    for name in ("kalman ca", "kalman ca + command", "kalman cv", "observer",
                 "observer + command"):
        for clock in ("wall", "cpu"):
            line = re.search(rf"bridge \+ {re.escape(name)} \({clock}\)\s+median\s+([\d.]+) ms"
                             rf"\s+p99\s+([\d.]+) ms", out)
            assert line, f"{name} ({clock}) missing from:\n{out}"
            assert 0 < float(line.group(1)) <= float(line.group(2))
