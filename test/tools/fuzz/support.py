"""Shared pieces of the fuzz tests: deterministic hypothesis settings, case budgets and the
findings already reported (so a bounded fuzz run stays green on them and red on new ones)."""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

from hypothesis import HealthCheck, settings

from uav_corridor.tools.fuzz.engine import Failure

#: scale every budget (e.g. UAV_CORRIDOR_FUZZ_SCALE=10 for a longer local run)
SCALE = float(os.environ.get("UAV_CORRIDOR_FUZZ_SCALE", "1"))
#: cases per target of the bounded mutation run (weighted per target by fuzz.CASE_WEIGHT)
ENGINE_CASES = round(1500 * SCALE)


def fuzz_settings(examples: int) -> settings:
    """Derandomized (same examples every run), no deadline (the machine is shared), no
    example database (nothing carried between runs)."""
    return settings(max_examples=max(1, round(examples * SCALE)), derandomize=True,
                    deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.data_too_large])


@dataclass(frozen=True)
class Finding:
    """A reported bug: which target's failures it explains (exception type + message)."""

    key: str
    target: str
    error: str  # regex on "<ExceptionType>: <message>"
    where: str

    def explains(self, failure: Failure) -> bool:
        return failure.target == self.target and re.match(self.error, failure.error) is not None


#: Bugs found by this suite and reported (docs/reliability.md "Findings"); each one also has an
#: xfail(strict=True) regression test in test_findings.py that turns red once it is fixed.
FINDINGS: tuple[Finding, ...] = ()  # every reported finding is fixed (test_findings.py)


def known(failure: Failure) -> bool:
    return any(f.explains(failure) for f in FINDINGS)
