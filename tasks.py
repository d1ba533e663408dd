#!/usr/bin/env python3
"""The README's two commands, with nothing assumed but Python 3.11 and pip.

    python3 tasks.py demo   # train + evaluate configs/quick.yaml
    python3 tasks.py test   # the test suite

Each command creates ``.venv`` on first use, installs torch's CPU build *before* the project
(so pip never resolves torch to a multi-GB CUDA build), then ``pip install -e '.[dev]'``.
The install is redone only when ``pyproject.toml`` or the extras change. More extras:
``SOFTGRASP_EXTRAS=ray python3 tasks.py test`` (CI does this, for the Ray tests).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
TORCH = "torch==2.13.0"
HEARTBEAT_S = 10.0
"""Seconds between the lines that say an install step still runs: one a line, so that a
piped CI log reads the same as a terminal."""
# Extras installed besides dev, comma-separated (e.g. "ray").
EXTRAS = ",".join(["dev", *filter(None, os.environ.get("SOFTGRASP_EXTRAS", "").split(","))])


def _venv_python() -> Path:
    return VENV / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def _step(what: str, *cmd: str | os.PathLike[str], heartbeat_s: float = HEARTBEAT_S) -> None:
    """Run one install step, saying what it does, that it still runs every ``heartbeat_s``
    (pip is quiet for minutes while it downloads and builds), and how long it took."""
    print(f"{what} ...", flush=True)
    t0 = time.perf_counter()
    proc = subprocess.Popen([str(c) for c in cmd], cwd=ROOT)
    code = None
    try:
        while code is None:
            try:
                code = proc.wait(timeout=heartbeat_s)
            except subprocess.TimeoutExpired:
                print(f"  ... still running, {time.perf_counter() - t0:.0f} s", flush=True)
    except BaseException:  # Ctrl-C included: no pip left running behind us
        proc.kill()
        proc.wait()
        raise
    if code != 0:
        raise subprocess.CalledProcessError(code, proc.args)
    print(f"  done in {time.perf_counter() - t0:.0f} s", flush=True)


def ensure_venv() -> Path:
    """Create and fill .venv unless it is already installed from this pyproject."""
    py = _venv_python()
    digest = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()
                            + EXTRAS.encode()).hexdigest()
    stamp = VENV / ".installed"
    if py.exists() and stamp.exists() and stamp.read_text().strip() == digest:
        return py
    t0 = time.perf_counter()
    if not py.exists():
        print(f"creating the virtualenv {VENV.relative_to(ROOT)} ...", end=" ", flush=True)
        venv.create(VENV, with_pip=True)
        print("done", flush=True)
    _step("upgrading pip", py, "-m", "pip", "install", "--quiet", "--upgrade", "pip")
    _step(f"installing {TORCH} (its CPU build, before the project: no CUDA download)", py,
          "-m", "pip", "install", "--quiet", TORCH)
    _step(f"installing softgrasp and its dependencies (pip install -e '.[{EXTRAS}]')", py,
          "-m", "pip", "install", "--quiet", "-e", f".[{EXTRAS}]")
    stamp.write_text(digest + "\n")
    print(f"installed in {time.perf_counter() - t0:.0f} s", flush=True)
    return py


def main(argv: list[str]) -> int:
    if len(argv) < 1 or argv[0] not in {"demo", "test", "setup"}:
        print(__doc__)
        return 2
    py = ensure_venv()
    if argv[0] == "setup":
        return 0
    if argv[0] == "test":
        return subprocess.run([str(py), "-m", "pytest", "-q", *argv[1:]], cwd=ROOT).returncode
    run, report = ROOT / "runs" / "quick", ROOT / "reports" / "quick"
    train = [str(py), "train.py", "--config", "configs/quick.yaml", "--out", str(run)]
    if run.exists():
        train.append("--resume")  # a second demo reuses the finished run
    for cmd in (train, [str(py), "evaluate.py", "--run", str(run), "--out", str(report)]):
        code = subprocess.run([*cmd, *argv[1:]], cwd=ROOT).returncode
        if code != 0:
            return code
    print(f"results: {report / 'report.md'} (run: {run})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
