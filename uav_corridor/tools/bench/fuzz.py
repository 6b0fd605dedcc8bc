"""`uav-corridor bench fuzz [--cases N] [--seed S] [--only NAME ...]`: a long fuzz run.

Runs `uav_corridor.tools.fuzz.engine` targets with N cases each (scaled per target by its case
cost, `targets.CASE_WEIGHT`), prints cases, accepted/rejected/failed counts, cases per second
and the slowest case per parser, then each distinct failure (exception type) with the first
input that caused it. Exit code 1 when any failure was found. The CI tests run the same
targets with a small fixed budget (test/fuzz/); this is the long run.
"""

from __future__ import annotations

import argparse

import uav_corridor.tools.fuzz.engine as fuzz
import uav_corridor.tools.fuzz.targets as targets


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cases", type=int, default=20000,
                        help="cases per parser before weighting (default 20000)")
    parser.add_argument("--seed", type=int, default=1,
                        help="random seed (the CI tests use 0; same seed, same cases)")
    parser.add_argument("--only", nargs="+", choices=sorted(targets.TARGETS), default=None,
                        help="run only these targets")


def run(args: argparse.Namespace) -> int:
    names = args.only or list(targets.TARGETS)
    print(f"fuzz: seed {args.seed}, {args.cases} cases per parser before weighting")
    print(f"{'parser':<26}{'cases':>8}{'accepted':>10}{'rejected':>10}{'failed':>8}"
          f"{'cases/s':>10}{'slowest ms':>12}")
    reports = []
    for name in names:
        target = targets.TARGETS[name]()
        try:
            report = fuzz.run_target(target, targets.cases_for(name, args.cases), args.seed,
                                     keep_failures=200)
        finally:
            target.close()
        reports.append(report)
        rate = report.cases / report.total_s if report.total_s > 0 else float("inf")
        print(f"{report.name:<26}{report.cases:>8}{report.accepted:>10}{report.rejected:>10}"
              f"{report.failure_count:>8}{rate:>10.0f}{report.slowest_case_s * 1e3:>12.1f}",
              flush=True)
    total = sum(r.cases for r in reports)
    failed = sum(r.failure_count for r in reports)
    print(f"{'total':<26}{total:>8}{'':>20}{failed:>8}")
    for report in reports:
        seen: set[str] = set()
        for failure in report.failures:
            kind = failure.error.split(":")[0]
            if kind in seen:
                continue
            seen.add(kind)
            print(f"\n{report.name}: {report.kinds.get(kind, 1)} x {failure.error}\n"
                  f"  first at case {failure.case}, input {failure.input_excerpt}")
    return 1 if failed else 0
