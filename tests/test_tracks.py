"""Each benchmark track's config, end to end on a tiny size (train.py, then evaluate.py)."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from softgrasp.experiments.config import load_config

ROOT = Path(__file__).resolve().parents[1]
TRACKS = {"paper_force": "configs/default.yaml",
          "paper_force_material": "configs/default_material.yaml",
          "paper_displacement": "configs/paper_displacement.yaml",
          "paper_displacement_material": "configs/paper_displacement_material.yaml",
          "household": "configs/household.yaml",
          "household_material": "configs/household_material.yaml"}
# A tiny size: few objects, short SB3 training (the trial's timing stays the track's own).
TINY = ("n_train_objects=8", "evaluate.n_objects=4", "evaluate.refine_rounds=1",
        "sb3.total_timesteps=16", "sb3.n_envs=1", "sb3.pretrain_epochs=20",
        "sb3.batch_size=8", "sb3.prefill=labels", "sb3.critic_pretrain_steps=50")


def run(*args: str) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=1500)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


@pytest.mark.parametrize("track", TRACKS)
def test_track_configs_load_and_say_what_they_are(track):
    cfg = load_config(ROOT / TRACKS[track])
    # The material track is the paper-force one on materials, at the fast schedule.
    assert cfg.env.schedule == ("fast" if track.endswith("material") else "exact")
    assert cfg.env.object_family.endswith("_paper") != track.endswith("material")
    assert cfg.env.control_mode == ("displacement" if track.startswith("paper_displacement")
                                    else "force")
    if track.startswith("household"):
        assert cfg.env.observe_friction and cfg.env.sensor_noise == pytest.approx(0.02)
        assert "friction" in cfg.table.keys


@pytest.mark.slow
@pytest.mark.parametrize("track", TRACKS)
def test_track_runs_end_to_end_on_a_tiny_config(track, tmp_path):
    sets = [a for s in TINY for a in ("--set", s)]
    out = tmp_path / "runs" / track
    run(str(ROOT / "train.py"), "--config", str(ROOT / TRACKS[track]), "--out", str(out),
        "--workers", "2", "--no-progress", *sets)
    rep = tmp_path / "reports" / track
    run(str(ROOT / "evaluate.py"), "--run", str(out), "--out", str(rep), "--no-progress")
    results = json.loads((rep / "results.json").read_text())
    assert results["control_mode"] == load_config(ROOT / TRACKS[track]).env.control_mode
    assert results["counts"]["requested"] == 4
    for name in ("table_interpolated", "supervised", "sb3", "coulomb_baseline"):
        assert name in results["methods"], name
    if track.startswith("household"):
        assert "coulomb_probed" in results["methods"]
        assert results["probe"]["friction"]["n"] >= 1
    else:
        assert "coulomb_probed" in results["methods_skipped"]
    for name, row in results["methods"].items():
        if row["success_rate"] > 0 and name != "table_recursive":
            assert row["median_accel_held_m_s2"] is not None, name
    rows = list(csv.DictReader((rep / "per_object.csv").open()))
    assert len(rows) == 4 and "table_interpolated_accel_held_m_s2" in rows[0]
    for png in ("shake.png", "dependence.png", "methods.png"):
        assert (rep / png).stat().st_size > 1000, png
    report = (rep / "report.md").read_text()
    assert "Shake test" in report and "dependence" in report
    assert all(math.isfinite(r["n"]) for r in results["methods"].values())
