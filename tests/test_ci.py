""".ci/run's verdict on a slow run that collects no test: a failure, unless .ci/empty_runs
says that none is meant. Run on a stand-in checkout whose test runs only print pytest's
closing lines, so no test suite runs inside this one."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# What the stand-in slow run prints and exits with: pytest's own closing lines and codes.
SLOW_RUNS = {
    "passes": ("2 passed, 300 deselected in 0.50s", 0),
    "collects nothing": ("300 deselected in 0.50s", 5),
    "fails": ("1 failed, 1 passed, 300 deselected in 0.50s", 1),
}


def _checkout(tmp_path: Path, slow: str, empty_runs: str | None = None) -> Path:
    (tmp_path / ".ci").mkdir(parents=True)
    shutil.copy2(ROOT / ".ci" / "run", tmp_path / ".ci" / "run")
    if empty_runs is not None:
        (tmp_path / ".ci" / "empty_runs").write_text(empty_runs)
    (tmp_path / "tasks.py").write_text('print("7 passed, 2 deselected in 1.00s")\n')
    line, code = SLOW_RUNS[slow]
    python = tmp_path / ".venv" / "bin" / "python"
    python.parent.mkdir(parents=True)
    python.write_text(f"#!/usr/bin/env bash\necho '{line}'\nexit {code}\n")
    python.chmod(0o755)
    return tmp_path


def _ci(checkout: Path) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(checkout / ".ci" / "run")], capture_output=True,
                          text=True, timeout=60)


@pytest.mark.parametrize(("slow", "code"), [("passes", 0), ("collects nothing", 1),
                                            ("fails", 1)])
def test_a_slow_run_that_collects_nothing_fails_ci(tmp_path, slow, code):
    proc = _ci(_checkout(tmp_path, slow))
    assert proc.returncode == code, proc.stdout + proc.stderr
    assert proc.stdout.strip().splitlines()[-1].startswith("total: ")  # the closing line
    if slow == "collects nothing":
        assert "the slow run collected no test" in proc.stderr


def test_empty_runs_lets_a_slow_run_collect_nothing_on_purpose(tmp_path):
    listed = _ci(_checkout(tmp_path / "a", "collects nothing",
                           "slow  # the slow tests moved to the nightly job\n"))
    assert listed.returncode == 0, listed.stdout + listed.stderr
    assert "as .ci/empty_runs says it may" in listed.stderr
    # Another name on the list does not excuse the slow run.
    other = _ci(_checkout(tmp_path / "b", "collects nothing", "slowest\n"))
    assert other.returncode == 1
