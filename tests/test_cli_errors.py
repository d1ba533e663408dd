"""Every user mistake on the command line fails before any work, in one line that names it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.test_cli import ROOT, TINY


def fails(*args: str, cwd: Path = ROOT) -> str:
    """Run a script that must refuse; return its one-line message."""
    proc = subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2, (proc.returncode, proc.stdout[-2000:], proc.stderr[-2000:])
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert "Traceback" not in proc.stderr, proc.stderr
    assert not any("oracle labels" in ln for ln in proc.stdout.splitlines())  # no work done
    return lines[-1]


@pytest.fixture()
def tiny(tmp_path) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return path


def train(*args: str) -> list[str]:
    return [str(ROOT / "train.py"), *args]


@pytest.mark.parametrize("edit, message", [
    (("sb3: {", "sb3: {total_timestep: 5, "), r"unknown setting(s) ['total_timestep'] in sb3"),
    (("n_train_objects: 6", "n_train_objects: 0"), "n_train_objects=0"),
    (("env: {", "env: {force_reference: weight, "), "env.force_reference='weight' is unknown"),
])
def test_config_errors_surface_at_load(tmp_path, tiny, edit, message):
    tiny.write_text(TINY.replace(*edit))
    line = fails(*train("--config", str(tiny), "--out", str(tmp_path / "r")))
    assert line.startswith("train.py: error:") and message in line


def test_an_override_typo_in_sb3_fails_at_load(tmp_path, tiny):
    line = fails(*train("--config", str(tiny), "--out", str(tmp_path / "r"),
                        "--set", "sb3.total_timestepz=500"))
    assert "unknown setting(s) ['total_timestepz'] in sb3" in line


def test_an_empty_config_is_refused(tmp_path):
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert "is empty" in fails(*train("--config", str(empty), "--out", str(tmp_path / "r")))


@pytest.mark.parametrize("value", ["0", "-2", "two"])
def test_worker_counts_must_be_positive_integers(tmp_path, tiny, value):
    line = fails(*train("--config", str(tiny), "--out", str(tmp_path / "r"), "--workers", value))
    assert "--workers" in line


def test_resume_needs_a_run(tmp_path, tiny):
    line = fails(*train("--config", str(tiny), "--out", str(tmp_path / "new"), "--resume"))
    assert "holds no run" in line


def test_resume_refuses_a_different_config(tmp_path, tiny):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text(TINY)
    other = tmp_path / "other.yaml"
    other.write_text(TINY.replace("seed: 0", "seed: 5"))
    line = fails(*train("--config", str(other), "--out", str(run), "--resume"))
    assert "differs from it (in 'seed')" in line
    line = fails(*train("--out", str(run), "--resume", "--set", "seed=7"))
    assert "differs" in line


def test_out_must_not_be_a_file(tmp_path, tiny):
    a_file = tmp_path / "f"
    a_file.write_text("x")
    assert "is a file" in fails(*train("--config", str(tiny), "--out", str(a_file)))


def test_evaluate_refuses_bad_numbers_and_runs(tmp_path):
    ev = str(ROOT / "evaluate.py")
    assert "--n-objects" in fails(ev, "--run", str(tmp_path), "--out", str(tmp_path / "o"),
                                  "--n-objects", "-3")
    assert "holds no config.yaml" in fails(ev, "--run", str(tmp_path), "--out",
                                           str(tmp_path / "o"))


def test_debug_shows_the_traceback(tmp_path):
    proc = subprocess.run([sys.executable, *train("--config", str(tmp_path / "none.yaml"),
                                                   "--out", str(tmp_path / "r"), "--debug")],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and "Traceback" in proc.stderr
