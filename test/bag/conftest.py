"""Fixtures of the bag tests: sample bags with every project type at known times."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from uav_corridor.bag.writer import BagWriter, WriterOptions
from uav_corridor.tools.samples.messages import project_messages

#: start of the sample recordings: 2024-01-01T00:00:00Z [ns]
T0_NS = 1_704_067_200_000_000_000
PERIOD_NS = 10_000_000

Written = list[tuple[str, Any, int]]


def write_sample(path: Path, rounds: int = 5, options: WriterOptions | None = None,
                 topics: set[str] | None = None) -> Written:
    """Write `rounds` of one message per project topic; returns (topic, msg, log ns)."""
    written: Written = []
    with BagWriter(path, options) as writer:
        for i in range(rounds):
            for k, (topic, msg) in enumerate(project_messages(i, T0_NS + i * PERIOD_NS).items()):
                if topics is not None and topic not in topics:
                    continue
                t_ns = T0_NS + i * PERIOD_NS + k * 1000  # log time a little after the stamp
                writer.write_message(topic, msg, t_ns)
                written.append((topic, msg, t_ns))
    return written


@pytest.fixture
def sample_bag(tmp_path: Path) -> Callable[..., tuple[Path, Written]]:
    def make(name: str = "sample.mcap", **kwargs: Any) -> tuple[Path, Written]:
        path = tmp_path / name
        return path, write_sample(path, **kwargs)

    return make
