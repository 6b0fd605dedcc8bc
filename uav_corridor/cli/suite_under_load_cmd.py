"""`uav-corridor suite-under-load`: the test suite on fresh clones while CPU burners run.

    uav-corridor suite-under-load                      # 3 runs, 2 burners
    uav-corridor suite-under-load --runs 1 --burners 2 -- test/control -x

Each run clones the repository's HEAD afresh (committed work only), starts the burners
(`python -c 'while True: pass'`), runs `./run test` in the clone and stops them (also on
Ctrl-C or a failure), then prints its pass/fail counts, the failures by name and its wall
time. Exit code 1 if any run failed (`uav_corridor.tools.suite_under_load`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from uav_corridor.tools.errors import UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=3, help="consecutive runs (default 3)")
    parser.add_argument("--burners", type=int, default=2,
                        help="CPU-bound processes running during each run (default 2)")
    parser.add_argument("--repo", type=Path, default=Path.cwd(),
                        help="the repository whose HEAD is cloned (default: here)")
    parser.add_argument("--workdir", type=Path, default=None,
                        help="scratch directory for the clone, its virtual environment, "
                             "the logs and JUnit files (default: a temporary directory, "
                             "removed at the end)")
    parser.add_argument("--timeout", type=float, default=3600.0, metavar="S",
                        help="wall-clock limit of one run [s]")
    parser.add_argument("--fresh-venv", action="store_true",
                        help="set the clone's virtual environment up anew (first run)")
    parser.add_argument("pytest_args", nargs="*", metavar="PYTEST_ARG",
                        help="passed on to ./run test (after --)")


def run(args: argparse.Namespace) -> int:
    from uav_corridor.tools.suite_under_load import (
        SuiteError,
        SuiteUnderLoad,
        git_root,
        scratch_dir,
    )

    if args.runs < 1 or args.burners < 0:
        raise UsageError("--runs must be at least 1 and --burners at least 0")
    try:
        repo = git_root(args.repo)
        with scratch_dir(args.workdir) as workdir:
            suite = SuiteUnderLoad(repo, workdir, args.runs, args.burners,
                                   pytest_args=args.pytest_args, timeout_s=args.timeout,
                                   keep_venv=not args.fresh_venv,
                                   report=lambda line: print(line, flush=True))
            results = suite.run()
    except SuiteError as exc:
        raise UsageError(str(exc)) from None
    failed = [r for r in results if not r.ok]
    print(f"suite-under-load: {len(results) - len(failed)} of {len(results)} runs passed "
          f"with {args.burners} burner(s)")
    return 1 if failed else 0
