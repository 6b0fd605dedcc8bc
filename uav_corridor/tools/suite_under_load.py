"""The test suite on fresh clones while other CPU-bound processes compete (issue 17).

`SuiteUnderLoad(repo, runs, burners).run()`: for each run, a fresh `git clone` of the
repository's HEAD (what is committed, nothing of the working tree) into a scratch
directory, `burners` processes that only burn a core (`python -c 'while True: pass'`),
then `./run test` in the clone; the burners are stopped when the suite ends, fails, times
out or is interrupted (Ctrl-C), and the suite's own processes with it. Each run gives its
pass/fail counts (from the JUnit XML pytest writes), the failures by test id, and its wall
time.

The clone is always at the same path (`<workdir>/repo`, replaced for every run), and its
`.venv` is a link to one virtual environment kept beside it (`<workdir>/venv`): `./run`
sets it up from the clone's requirements.lock on the first run (timed apart, as setup)
and finds it current afterwards, so every run tests a fresh checkout without reinstalling
1.3 GB of wheels. `keep_venv=False` removes it first.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

#: what a burner runs: one core, nothing else
BURN = "while True: pass"
#: the suite's command in the clone; the JUnit XML path is appended
TEST_COMMAND = ("./run", "test")


class SuiteError(RuntimeError):
    """A run that could not be made (no git repository, clone or setup failed)."""


@dataclass(frozen=True)
class RunResult:
    index: int
    passed: int
    failed: int  # failures and errors
    skipped: int
    failures: tuple[str, ...]  # test ids (file::name) that failed or errored
    wall_s: float
    returncode: int
    setup_s: float = 0.0  # the clone and, on the first run, the virtual environment

    @property
    def ok(self) -> bool:
        return self.returncode == 0 and self.failed == 0

    def line(self) -> str:
        return (f"run {self.index}: {self.passed} passed, {self.failed} failed, "
                f"{self.skipped} skipped in {self.wall_s:.0f} s (exit {self.returncode}"
                + (f", setup {self.setup_s:.0f} s" if self.setup_s >= 1 else "") + ")")


def junit_counts(path: Path) -> tuple[int, int, int, tuple[str, ...]]:
    """(passed, failed + errored, skipped, failed ids) of a pytest JUnit XML file."""
    root = ET.parse(path).getroot()
    passed = failed = skipped = 0
    failures = []
    for case in root.iter("testcase"):
        outcome = {child.tag for child in case}
        name = f"{case.get('classname', '')}::{case.get('name', '')}"
        if outcome & {"failure", "error"}:
            failed += 1
            failures.append(name)
        elif "skipped" in outcome:
            skipped += 1
        else:
            passed += 1
    return passed, failed, skipped, tuple(failures)


class Burners:
    """`count` CPU-bound processes, started on entry and stopped (by their pids) on exit."""

    def __init__(self, count: int, python: str = sys.executable) -> None:
        self.count = count
        self.python = python
        self.processes: list[subprocess.Popen] = []

    def __enter__(self) -> Burners:
        try:
            for _ in range(self.count):
                self.processes.append(subprocess.Popen(
                    [self.python, "-c", BURN], stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *_exc: object) -> None:
        self.stop()

    @property
    def pids(self) -> list[int]:
        return [p.pid for p in self.processes]

    def stop(self) -> None:
        for p in self.processes:
            if p.poll() is None:
                p.terminate()
        for p in self.processes:
            try:
                p.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self.processes = []


def git_root(path: Path) -> Path:
    try:
        out = subprocess.run(["git", "-C", str(path), "rev-parse", "--show-toplevel"],
                             capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        raise SuiteError(f"{path} is not in a git repository") from exc
    return Path(out.stdout.strip())


@dataclass
class SuiteUnderLoad:
    repo: Path
    workdir: Path
    runs: int = 3
    burners: int = 2
    pytest_args: Sequence[str] = ()
    test_command: Sequence[str] = TEST_COMMAND
    timeout_s: float = 3600.0
    keep_venv: bool = True
    report: Callable[[str], None] = print
    results: list[RunResult] = field(default_factory=list)

    @property
    def clone(self) -> Path:
        return self.workdir / "repo"

    def _clone(self) -> str:
        """A fresh clone of HEAD at `clone`, its .venv linked to the kept one; the commit."""
        shutil.rmtree(self.clone, ignore_errors=True)
        try:
            subprocess.run(["git", "clone", "--quiet", "--no-hardlinks", str(self.repo),
                            str(self.clone)], check=True, capture_output=True, text=True)
        except subprocess.CalledProcessError as exc:
            raise SuiteError(f"git clone failed: {exc.stderr.strip()}") from None
        venv = self.workdir / "venv"
        if not (venv / "bin" / "python").exists():  # venv refuses a symlinked directory
            python3 = shutil.which("python3") or sys.executable  # ./run's interpreter
            subprocess.run([python3, "-m", "venv", str(venv)], check=True,
                           capture_output=True)
        (self.clone / ".venv").symlink_to(venv, target_is_directory=True)
        head = subprocess.run(["git", "-C", str(self.clone), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True)
        return head.stdout.strip()

    def run(self) -> list[RunResult]:
        self.workdir.mkdir(parents=True, exist_ok=True)
        if not self.keep_venv:
            shutil.rmtree(self.workdir / "venv", ignore_errors=True)
        for index in range(1, self.runs + 1):
            started = time.monotonic()
            commit = self._clone()
            setup_s = time.monotonic() - started
            self.report(f"run {index}/{self.runs}: clone of {commit} in {self.clone}, "
                        f"{self.burners} burner(s)")
            result = self._run_once(index)
            result = RunResult(result.index, result.passed, result.failed, result.skipped,
                               result.failures, result.wall_s, result.returncode,
                               setup_s + result.setup_s)
            self.results.append(result)
            self.report(result.line())
            for name in result.failures:
                self.report(f"    FAILED {name}")
        return self.results

    def _run_once(self, index: int) -> RunResult:
        junit = self.workdir / f"junit-{index}.xml"
        junit.unlink(missing_ok=True)
        log = self.workdir / f"run-{index}.log"
        setup_s = self._setup() if self.test_command == TEST_COMMAND else 0.0
        command = [*self.test_command, *self.pytest_args, f"--junitxml={junit}"]
        env = {k: v for k, v in os.environ.items()
               if k not in ("VIRTUAL_ENV", "PYTHONPATH", "ROS_DOMAIN_ID")}
        with Burners(self.burners), log.open("w") as out:
            started = time.monotonic()
            code = _run_group(command, self.clone, env, out, self.timeout_s)
            wall = time.monotonic() - started
        if not junit.exists():
            return RunResult(index, 0, 1, 0, (f"(no test report; see {log})",), wall, code,
                             setup_s)
        passed, failed, skipped, failures = junit_counts(junit)
        return RunResult(index, passed, failed, skipped, failures, wall, code, setup_s)

    def _setup(self) -> float:
        """`./run --help` once: sets the kept virtual environment up (no burners)."""
        started = time.monotonic()
        result = subprocess.run(["./run", "--help"], cwd=self.clone, capture_output=True,
                                text=True)
        if result.returncode != 0:
            raise SuiteError(f"./run could not set up the clone: {result.stderr.strip()}")
        return time.monotonic() - started


def _run_group(command: Sequence[str], cwd: Path, env: dict[str, str], out: object,
               timeout_s: float) -> int:
    """Run `command` in a process group of its own; on timeout or Ctrl-C the whole group
    (the suite's nodes, sims and flights) is stopped: SIGINT, then SIGKILL."""
    proc = subprocess.Popen(list(command), cwd=cwd, env=env, stdout=out,
                            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        return proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        _stop_group(proc)
        return -1
    except BaseException:
        _stop_group(proc)
        raise


def _stop_group(proc: subprocess.Popen) -> None:
    for sig, wait_s in ((signal.SIGINT, 20.0), (signal.SIGKILL, 5.0)):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout=wait_s)
            return
        except subprocess.TimeoutExpired:
            continue


@contextlib.contextmanager
def scratch_dir(path: Path | None) -> Iterator[Path]:
    """`path` (kept), or a temporary directory removed afterwards."""
    if path is not None:
        path.mkdir(parents=True, exist_ok=True)
        yield path
        return
    import tempfile

    with tempfile.TemporaryDirectory(prefix="uav-corridor-load-") as tmp:
        yield Path(tmp)
