"""tasks.py's install steps say that they still run while pip is silent, and fail as
``subprocess.run(check=True)`` did (tasks.py itself is not run: it would reinstall .venv)."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEARTBEAT_S = 1.0
SLOW_S = 2.5
"""A fake step's length: two heartbeats and a half."""


def _tasks():
    spec = importlib.util.spec_from_file_location("tasks", ROOT / "tasks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_slow_step_prints_a_heartbeat_with_its_elapsed_time(capsys):
    _tasks()._step("sleeping", sys.executable, "-c", f"import time; time.sleep({SLOW_S})",
                   heartbeat_s=HEARTBEAT_S)
    lines = capsys.readouterr().out.splitlines()
    beats = [line for line in lines if "still running" in line]
    assert lines[0] == "sleeping ..." and lines[-1].startswith("  done in ")
    assert len(beats) >= int(SLOW_S // HEARTBEAT_S)
    assert all(re.fullmatch(r"  \.\.\. still running, \d+ s", beat) for beat in beats)


def test_a_quick_step_prints_no_heartbeat(capsys):
    _tasks()._step("nothing", sys.executable, "-c", "pass", heartbeat_s=10 * SLOW_S)
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "nothing ..." and len(lines) == 2 and lines[1].startswith("  done in ")


def test_a_failed_step_raises_with_its_exit_code():
    with pytest.raises(subprocess.CalledProcessError) as info:
        _tasks()._step("failing", sys.executable, "-c", "raise SystemExit(3)")
    assert info.value.returncode == 3
