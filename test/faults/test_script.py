"""Fault scripts: steps, their validation, the YAML parser (hypothesis), the scenarios."""

from __future__ import annotations

import math

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_corridor.faults.scenarios import SCENARIOS, Scenario
from uav_corridor.faults.schedule import FaultScriptError
from uav_corridor.faults.script import LINKS, PHASES, Step, load_script, parse_script

SCRIPT = """
- {target: vicon, kind: loss, probability: 0.2}
- {target: vicon, kind: blackout, phase: hover_start, after_s: 1.5, duration_s: 0.3}
- {target: camera, kind: black, phase: corridor, after_s: 7, duration_s: 2}
- {target: radio, kind: corrupt, phase: hover_end, duration_s: 0.5, flips: 2,
   direction: forward}
- {target: "node:vanishing_point_node", kind: kill, phase: hover_start, after_s: 0.5}
"""


def test_a_script_parses_into_steps_that_resolve_on_their_phase() -> None:
    loss, blackout, black, corrupt, kill = load_script(SCRIPT)
    assert loss.phase == "" and math.isinf(loss.duration_s) and loss.probability == 0.2
    fault = blackout.fault(anchor_s=10.0)
    assert (fault.kind, fault.start_s, fault.end_s) == ("blackout", 11.5, pytest.approx(11.8))
    assert black.fault(3.0).is_frame_fault and black.after_s == 7.0
    assert corrupt.fault(0.0).flips == 2 and corrupt.direction == "forward"
    assert kill.is_kill and kill.node == "vanishing_point_node" and kill.start_s(2.0) == 2.5
    assert kill.describe() == "kill vanishing_point_node at hover_start + 0.5 s"
    assert loss.describe() == "vicon loss at start + 0 s to the end, p = 0.2"


@pytest.mark.parametrize("text, match", [
    ("[]", "non-empty list"),
    ("{target: vicon}", "non-empty list"),
    ("- 3", r"script\[0\]: a step must be a mapping"),
    ("- {kind: loss}", "'target' is required"),
    ("- {target: vicon, kind: loss, colour: red}", r"unknown keys \['colour'\]"),
    ("- {target: wifi, kind: loss}", "target must be one of vicon, radio, camera"),
    ("- {target: camera, kind: loss}", "the camera link takes freeze"),
    ("- {target: vicon, kind: black}", "a UDP link takes blackout"),
    ("- {target: 'node:mocap bridge', kind: kill}", "invalid node name"),
    ("- {target: 'node:mocap_bridge', kind: blackout}", "kind must be 'kill'"),
    ("- {target: vicon, kind: loss, phase: cruise}", "unknown phase 'cruise'"),
    ("- {target: vicon, kind: loss, after_s: -1}", "after_s must be in 0..1e5"),
    ("- {target: vicon, kind: loss, after_s: .nan}", "after_s must be in 0..1e5"),
    ("- {target: vicon, kind: loss, duration_s: 0}", "duration_s must be > 0"),
    ("- {target: vicon, kind: loss, probability: 2}", r"probability must be in \[0, 1\]"),
    ("- {target: vicon, kind: loss, probability: true}", "probability must be a number"),
    ("- {target: vicon, kind: corrupt, flips: 1.5}", "flips must be an integer"),
    ("- {target: 3, kind: loss}", "target must be a string"),
    ("- {target: vicon, kind: loss, direction: up}", "direction must be one of"),
    ("- [unclosed", "not valid YAML"),
    ("- " * 3000 + "x", "nested too deeply|not valid YAML"),
])
def test_bad_scripts_are_refused_with_where_and_why(text: str, match: str) -> None:
    with pytest.raises(FaultScriptError, match=match):
        load_script(text)


def test_scripts_have_a_step_limit() -> None:
    with pytest.raises(FaultScriptError, match="at most 1000 steps"):
        parse_script([{"target": "vicon", "kind": "loss"}] * 1001)


_values = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                    st.sampled_from(["vicon", "radio", "camera", "node:mocap_bridge", "kill",
                                     "loss", "black", "hover_start", "forward"]))
_steps = st.dictionaries(st.sampled_from(["target", "kind", "phase", "after_s", "duration_s",
                                          "probability", "flips", "hold", "direction",
                                          "extra"]), _values, max_size=9)


@settings(max_examples=400, derandomize=True, database=None)
@given(st.lists(st.one_of(_steps, _values), max_size=5))
def test_the_parser_accepts_valid_steps_or_says_why_not(data: list) -> None:
    try:
        steps = parse_script(data)
    except FaultScriptError as exc:
        assert str(exc)
        return
    for step in steps:
        assert step.target in LINKS or step.is_kill
        assert step.phase in PHASES and 0 <= step.after_s <= 1e5
        if not step.is_kill:
            assert step.fault(0.0).duration_s > 0


@settings(max_examples=100, derandomize=True, database=None)
@given(st.builds(Step, target=st.sampled_from(["vicon", "radio"]),
                 kind=st.sampled_from(["blackout", "loss", "corrupt", "duplicate", "reorder"]),
                 phase=st.sampled_from(PHASES), after_s=st.floats(0, 100),
                 duration_s=st.floats(0.01, 100), probability=st.floats(0, 1)))
def test_a_step_survives_a_yaml_round_trip(step: Step) -> None:
    text = yaml.safe_dump([{k: getattr(step, k) for k in
                            ("target", "kind", "phase", "after_s", "duration_s",
                             "probability", "flips", "hold", "direction")}])
    assert load_script(text) == (step,)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_is_runnable_as_specified(name: str) -> None:
    scenario = SCENARIOS[name]
    assert scenario.steps and scenario.expected and scenario.radio in ("dsm2", "mavlink")
    killed = {s.node for s in scenario.kills}
    assert killed == {node for node, _policy in scenario.restart}  # every kill is restarted
    assert all(policy == "on-failure" for _node, policy in scenario.restart)


def test_a_scenario_needs_a_known_ending() -> None:
    with pytest.raises(ValueError, match="end must be one of"):
        Scenario("x", "", "", (), end="whenever")
