"""`uav-corridor suite-under-load`'s mechanics on a tiny fake repository (never the real
suite): fresh clones of HEAD, burners running during each run and stopped after, counts
and failures from the JUnit file, exit code 1 when a run failed, a hung run stopped."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import psutil
import pytest

from uav_corridor.cli.main import main
from uav_corridor.tools.suite_under_load import (
    BURN,
    Burners,
    SuiteUnderLoad,
    _run_group,
    junit_counts,
)

#: the fake repository's ./run: `--help` (the setup) or `test ... --junitxml=PATH`. It
#: fails its second test on every second call (a counter outside the clone), writes which
#: burners it saw running (its siblings: other burners on the machine are not ours) and
#: the version of the file it was cloned with.
FAKE_RUN = textwrap.dedent(f"""\
    #!{sys.executable}
    import os, sys
    from pathlib import Path
    import psutil
    if sys.argv[1:] == ["--help"]:
        sys.exit(0)
    state = Path(os.environ["FAKE_STATE"])
    calls = int(state.read_text()) + 1 if state.exists() else 1
    state.write_text(str(calls))
    burners = [p.pid for p in psutil.process_iter(["cmdline", "ppid"])
               if p.info["ppid"] == os.getppid()
               and {BURN!r} in " ".join(p.info["cmdline"] or [])]  # ours: our siblings
    (state.parent / f"seen-{{calls}}").write_text(
        f"{{len(burners)}} {{Path('version.txt').read_text().strip()}}")
    (state.parent / f"pids-{{calls}}").write_text(" ".join(map(str, burners)))
    junit = next(a.split("=", 1)[1] for a in sys.argv if a.startswith("--junitxml="))
    fail = calls % 2 == 0
    second = '<failure message="boom"/>' if fail else ""
    Path(junit).write_text(
        '<testsuites><testsuite>'
        '<testcase classname="test.test_a" name="test_one"/>'
        f'<testcase classname="test.test_a" name="test_two">{{second}}</testcase>'
        '<testcase classname="test.test_b" name="test_skip"><skipped/></testcase>'
        '</testsuite></testsuites>')
    sys.exit(1 if fail else 0)
    """)


@pytest.fixture
def fake_repo(tmp_path: Path) -> Path:
    repo = tmp_path / "fake"
    repo.mkdir()
    (repo / "run").write_text(FAKE_RUN)
    (repo / "run").chmod(0o755)
    (repo / "version.txt").write_text("committed\n")
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "fake"], check=True)
    (repo / "version.txt").write_text("uncommitted\n")  # the working tree is not cloned
    return repo


def test_two_runs_on_fresh_clones_with_burners(fake_repo: Path, tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture) -> None:
    state = tmp_path / "state" / "calls"
    state.parent.mkdir()
    monkeypatch.setenv("FAKE_STATE", str(state))
    with pytest.raises(SystemExit) as exit_info:
        main(["suite-under-load", "--repo", str(fake_repo), "--workdir",
              str(tmp_path / "work"), "--runs", "2", "--burners", "2"])
    assert exit_info.value.code == 1  # the second run failed
    out = capsys.readouterr().out
    assert "run 1: 2 passed, 0 failed, 1 skipped in" in out
    assert "run 2: 1 passed, 1 failed, 1 skipped in" in out
    assert "    FAILED test.test_a::test_two" in out
    assert "suite-under-load: 1 of 2 runs passed with 2 burner(s)" in out
    for call in (1, 2):  # both burners ran during each run, on a clone of HEAD
        assert (state.parent / f"seen-{call}").read_text() == "2 committed"
        for pid in map(int, (state.parent / f"pids-{call}").read_text().split()):
            assert not psutil.pid_exists(pid)  # stopped (and reaped) afterwards


def test_a_run_without_a_report_counts_as_failed(fake_repo: Path, tmp_path: Path) -> None:
    lines: list[str] = []
    suite = SuiteUnderLoad(fake_repo, tmp_path / "work", runs=1, burners=0,
                           test_command=(sys.executable, "-c", "raise SystemExit(3)"),
                           report=lines.append)
    (result,) = suite.run()
    assert not result.ok and result.returncode == 3 and result.failed == 1
    assert "no test report" in result.failures[0]


def test_burners_stop_when_the_block_fails() -> None:
    with pytest.raises(RuntimeError), Burners(2) as burners:
        pids = burners.pids
        assert all(psutil.pid_exists(pid) for pid in pids)
        raise RuntimeError("the suite failed")
    for pid in pids:
        assert not psutil.pid_exists(pid) or \
            psutil.Process(pid).status() == psutil.STATUS_ZOMBIE


def test_a_run_past_its_timeout_is_stopped_with_its_children(tmp_path: Path) -> None:
    """The suite's node processes and flights go with it (its own process group)."""
    pid_file = tmp_path / "child.pid"
    script = (f"import subprocess, sys, time; p = subprocess.Popen([sys.executable, '-c', "
              f"'import time; time.sleep(60)']); open({str(pid_file)!r}, 'w').write("
              f"str(p.pid)); time.sleep(60)")
    started = time.monotonic()
    with (tmp_path / "log").open("w") as log:
        code = _run_group([sys.executable, "-c", script], tmp_path, dict(os.environ), log,
                          timeout_s=2.0)
    assert code == -1 and time.monotonic() - started < 40.0
    child = int(pid_file.read_text())
    deadline = time.monotonic() + 10.0
    while psutil.pid_exists(child) and time.monotonic() < deadline:
        if psutil.Process(child).status() == psutil.STATUS_ZOMBIE:
            break
        time.sleep(0.05)
    assert not psutil.pid_exists(child) or \
        psutil.Process(child).status() == psutil.STATUS_ZOMBIE


def test_junit_counts(tmp_path: Path) -> None:
    path = tmp_path / "j.xml"
    path.write_text('<testsuite><testcase classname="a" name="x"/>'
                    '<testcase classname="a" name="y"><error message="e"/></testcase>'
                    '<testcase classname="b" name="z"><skipped/></testcase></testsuite>')
    assert junit_counts(path) == (1, 1, 1, ("a::y",))
