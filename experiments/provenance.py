"""Where a result came from: the command line and the git commit of the code that ran it."""

from __future__ import annotations

import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
# The checkout's folders that are rooms of the installed package (pyproject's package-dir).
ROOMS = ("envs", "agents", "experiments")
COMMAND_PREFIX = "softgrasp-"
"""The installed commands' names start with this (pyproject's [project.scripts])."""
PROVENANCE_FILE = "provenance.json"
"""Written by train.py into the run directory; evaluate.py copies it into results.json."""


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                             timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def _interpreter_args(script: Path) -> list[str]:
    """How to run ``script`` again from the repository root: an installed command by its
    name, a module of the package (run as ``python -m``, which is how its own imports
    resolve) by its installed dotted name, else its path."""
    if script.name.startswith(COMMAND_PREFIX) and script.suffix in ("", ".exe"):
        return [script.stem]
    if (not script.is_absolute() and script.suffix == ".py" and len(script.parts) > 1
            and script.parts[0] in ROOMS and (ROOT / script.parent / "__init__.py").is_file()):
        return ["python", "-m", ".".join(["softgrasp", *script.with_suffix("").parts])]
    return ["python", str(script)]


def provenance(argv: list[str] | None = None) -> dict[str, Any]:
    """``{"command", "commit", "dirty"}`` for this process (commit None outside git)."""
    args = sys.argv if argv is None else argv
    script = Path(args[0])
    try:
        script = script.resolve().relative_to(ROOT)
    except ValueError:
        pass
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {"command": shlex.join([*_interpreter_args(script), *args[1:]]),
            "commit": _git("rev-parse", "--short=12", "HEAD"),
            "dirty": bool(status) if status is not None else None}
