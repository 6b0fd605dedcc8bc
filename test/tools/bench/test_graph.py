"""`uav-corridor bench graph`: the backlog measure, and one short end-to-end run."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from uav_corridor.tools.bench.graph import RunFigures, backlog_ms


def figures(latencies_ms: list[float]) -> RunFigures:
    n = len(latencies_ms)
    return RunFigures(30.0, np.array(latencies_ms), np.array([]), np.arange(n) / 30.0, 30.0,
                      30.0, 0.0, n, n / 30.0, {})


def test_backlog_is_the_growth_of_the_median_latency() -> None:
    assert backlog_ms(figures([5.0] * 40)) == 0.0
    growing = figures(list(np.linspace(5.0, 45.0, 40)))
    assert backlog_ms(growing) == pytest.approx(30.0, abs=1.0)
    assert np.isnan(backlog_ms(figures([5.0] * 4)))  # too short to say


@pytest.mark.slow
def test_bench_graph_runs_and_prints_the_figures() -> None:
    out = subprocess.run([sys.executable, "-m", "uav_corridor", "bench", "graph", "--rates",
                          "30", "--seconds", "2", "--warmup-s", "0.5", "--frames", "2"],
                         capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stderr[-3000:]
    text = out.stdout
    assert "baseline: library alone" in text
    assert "stamp -> pose (3 hops)" in text and "median" in text
    assert "latency growth" in text


def test_bad_arguments_are_one_line_errors() -> None:
    out = subprocess.run([sys.executable, "-m", "uav_corridor", "bench", "graph", "--frames",
                          "0"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert out.stderr.strip().endswith("--frames must be >= 1 and --seconds > 0")
