"""The built wheel, installed in a fresh virtualenv and used from a folder that holds its own
``envs``, ``agents`` and ``evaluation`` packages, as a user's RL project would: the envs are
registered with no import of softgrasp, its data files travel inside the package, and it
adds no generic top-level name to site-packages."""

from __future__ import annotations

import shutil
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
USER_CODE = """
import gymnasium as gym
import envs, agents, evaluation
assert {envs.OWNER, agents.OWNER, evaluation.OWNER} == {"user"}, "the user's packages won"
ids = sorted(i for i in gym.registry if i.startswith("SoftGrasp/"))
e = gym.make("SoftGrasp/SqueezeLift-v1")
e.reset(seed=0)
_, _, terminated, _, info = e.step(e.action_space.sample())
import softgrasp
print("ids", ids, "outcome", info["outcome"], "version", softgrasp.__version__)
"""


# What a checkout holds besides its source (at its top: experiments/reporting is source).
_CLUTTER = {".venv", ".git", "runs", "reports", "results", "build", "dist"}


def _checkout_clutter(folder: str, names: list[str]) -> set[str]:
    top = Path(folder) == ROOT
    return {n for n in names if (top and n in _CLUTTER) or n == "__pycache__"
            or n.endswith(".egg-info")}


def _run(*cmd: str | Path, cwd: Path | None = None) -> str:
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True,
                          timeout=1200)
    assert proc.returncode == 0, f"{cmd}: {proc.stderr[-3000:]}"
    return proc.stdout


@pytest.mark.slow
def test_the_wheel_works_from_a_foreign_folder(tmp_path):
    # A copy of the source: setuptools builds in the source folder (build/), not in ROOT.
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=_checkout_clutter)
    _run(sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", tmp_path / "dist", src)
    (wheel,) = (tmp_path / "dist").glob("softgrasp-*.whl")
    venv.create(tmp_path / "v", with_pip=True)
    py = tmp_path / "v" / "bin" / "python"
    _run(py, "-m", "pip", "install", "-q", wheel)  # the envs only: no extra
    files = _run(py, "-m", "pip", "show", "-f", "softgrasp")
    top = {line.strip().split("/")[0] for line in files.splitlines()[1:]
           if line.startswith("  ")}
    assert not top & {"envs", "agents", "evaluation", "experiments", "configs"}, top
    assert {"softgrasp", "softgrasp-gymnasium.pth"} <= top
    assert "torch" not in _run(py, "-m", "pip", "list")
    user = tmp_path / "user"
    for name in ("envs", "agents", "evaluation"):
        (user / name).mkdir(parents=True)
        (user / name / "__init__.py").write_text('OWNER = "user"\n')
    out = _run(py, "-c", USER_CODE, cwd=user)
    assert "'SoftGrasp/SqueezeLift-v1'" in out and "version 0." in out, out
