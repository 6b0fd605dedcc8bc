"""Bounded mutation fuzzing of every parser of outside data (`uav_corridor.tools.fuzz.engine`).

Each target runs a fixed, seeded set of cases (the same every run): structure-aware inputs
built from the wire/file layout, then mutated. A case must be accepted (and pass the
target's property checks) or rejected with the parser's typed error; anything else fails the
test, except failures explained by a finding already reported (support.FINDINGS).
"""

from __future__ import annotations

import collections

import pytest

import uav_corridor.tools.fuzz.engine as fuzz
import uav_corridor.tools.fuzz.targets as targets

from .support import ENGINE_CASES, known

#: targets whose seeds are valid inputs, so a working fuzzer must produce both outcomes
BOTH_OUTCOMES = {"vicon", "dsm_frame", "link_url", "camera_info", "graph"}


@pytest.mark.timeout(120)
@pytest.mark.parametrize("name", list(targets.TARGETS))
def test_bounded_fuzz_run_has_no_unknown_failure(name: str,
                                                 fuzz_cases: collections.Counter) -> None:
    target = targets.TARGETS[name]()
    try:
        report = fuzz.run_target(target, targets.cases_for(name, ENGINE_CASES), seed=0,
                                 is_known=known)
    finally:
        target.close()
    fuzz_cases[f"{target.name} (mutation)"] += report.cases
    assert report.cases == targets.cases_for(name, ENGINE_CASES)
    assert not report.failures, "\n".join(
        f"case {f.case}: {f.error}\n    input: {f.input_excerpt}" for f in report.failures)
    if name in BOTH_OUTCOMES:
        assert report.accepted and report.rejected, report


def test_runner_classifies_outcomes_and_is_deterministic() -> None:
    """The runner itself: accepted / rejected (typed error) / failure (anything else)."""
    def check(value: int) -> None:
        if value % 3 == 1:
            raise ValueError("clean")
        if value % 3 == 2:
            raise KeyError("bug")

    target = fuzz.Target("t", "test", lambda rng: rng.randrange(1000), check, (ValueError,))
    first = fuzz.run_target(target, 300, seed=5)
    again = fuzz.run_target(target, 300, seed=5)
    assert first.cases == 300 and first.accepted + first.rejected + first.failure_count == 300
    assert first.accepted and first.rejected and first.failure_count
    assert first.kinds == {"KeyError": first.failure_count}
    assert [f.case for f in first.failures] == [f.case for f in again.failures]
    assert fuzz.run_target(target, 300, seed=6).failures != first.failures


def test_mutators_change_inputs_and_respect_the_size_limit() -> None:
    import random

    rng = random.Random(3)
    seed = bytes(range(64))
    outputs = [fuzz.mutate_bytes(seed, rng, max_len=80) for _ in range(500)]
    assert all(len(out) <= 80 for out in outputs)
    assert sum(out != seed for out in outputs) > 450
    texts = [fuzz.mutate_text("a: 1\nb: [1, 2]\n", rng) for _ in range(200)]
    assert len(set(texts)) > 100
