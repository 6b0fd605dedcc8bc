"""Config fields, range checks, defaults and the generated parameter files."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest
import yaml

from uav_corridor.util.config import build, check_ranges, defaults, flatten, param
from uav_corridor.util.config_yaml import parameter_file


@dataclass(frozen=True)
class Inner:
    threshold_px: float = param(2.0, "inlier threshold", min=0.1, max=10.0, unit="px")


@dataclass(frozen=True)
class Outer:
    rate_hz: float = param(30.0, "frame rate", min=1.0, max=120.0, unit="Hz")
    mode: str = param("a", "mode", choices=("a", "b"))
    names: tuple[str, ...] = param((), "names")
    inner: Inner = field(default_factory=Inner)


@pytest.mark.parametrize("config, match", [
    (Outer(rate_hz=0.5), "below its minimum"),
    (Outer(rate_hz=500.0), "above its maximum"),
    (Outer(mode="c"), "not one of"),
    (Outer(inner=Inner(threshold_px=50.0)), "threshold_px=50.0 is above"),
])
def test_check_ranges(config: Outer, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        check_ranges(config)


def test_defaults_and_flatten() -> None:
    assert defaults(Outer) == {"rate_hz": 30.0, "mode": "a", "names": [],
                               "inner": {"threshold_px": 2.0}}
    assert flatten(defaults(Outer)) == {"rate_hz": 30.0, "mode": "a", "names": [],
                                        "inner.threshold_px": 2.0}


def test_parameter_file_round_trips_and_documents_each_parameter() -> None:
    text = parameter_file("my_node", Outer, "header line")
    assert text.startswith("# header line\nmy_node:\n  ros__parameters:\n")
    assert "# frame rate [Hz] (range 1.0 .. 120.0)" in text
    assert "# mode (one of: a, b)" in text
    assert yaml.safe_load(text) == {"my_node": {"ros__parameters": defaults(Outer)}}


def test_build_from_a_nested_mapping() -> None:
    built = build(Outer, {"rate_hz": 10.0, "names": ["a"], "inner": {"threshold_px": 3.0}})
    assert built == Outer(rate_hz=10.0, names=("a",), inner=Inner(threshold_px=3.0))
    with pytest.raises(ValueError, match="unknown Outer fields"):
        build(Outer, {"colour": 1})
    with pytest.raises(ValueError, match="above its maximum"):
        build(Outer, {"inner": {"threshold_px": 30.0}})
