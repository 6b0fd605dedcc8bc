"""Fuzz-test plugin: counts the cases tried per parser and prints them at the end of the run.

Every fuzz test adds its cases to the session-wide `fuzz_cases` counter (parser name -> cases);
`pytest_terminal_summary` prints the table (the one in docs/reliability.md), and writes it as
JSON to the file named by UAV_CORRIDOR_FUZZ_COUNTS when that variable is set.
"""

from __future__ import annotations

import collections
import json
import os

import pytest

_COUNTS = pytest.StashKey[collections.Counter]()


@pytest.fixture(scope="session")
def fuzz_cases(pytestconfig: pytest.Config) -> collections.Counter:
    """Session-wide cases-per-parser counter (session scope: usable inside @given tests)."""
    return pytestconfig.stash.setdefault(_COUNTS, collections.Counter())


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter, exitstatus: int,
                            config: pytest.Config) -> None:
    counts = config.stash.get(_COUNTS, None)
    if not counts:
        return
    terminalreporter.section("fuzz cases per parser")
    width = max(len(name) for name in counts)
    for name, n in sorted(counts.items()):
        terminalreporter.write_line(f"{name:<{width}}  {n:>7d}")
    terminalreporter.write_line(f"{'total':<{width}}  {sum(counts.values()):>7d}")
    out = os.environ.get("UAV_CORRIDOR_FUZZ_COUNTS")
    if out:
        with open(out, "w") as handle:
            json.dump(dict(sorted(counts.items())), handle, indent=1)
