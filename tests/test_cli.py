"""train.py and evaluate.py end to end, as a user runs them, on a tiny config."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from softgrasp.envs.model.objects import OBJECTS_DIR
from softgrasp.experiments.results import METHOD_FIELDS, RESULTS_SCHEMA, schema_markdown
from softgrasp.experiments.scoring import METHODS, wilson_interval

ROOT = Path(__file__).resolve().parents[1]
TINY = """
seed: 0
n_train_objects: 6
env: {backend: particles, object_family: train_paper, probe_forces_n: [0.5, 1.0, 1.5]}
trial: {squeeze_settle_s: 0.1, lift_duration_s: 0.3, hold_s: 0.1}
oracle: {batch_size: 8, settings: {tol: 0.05}}
sb3: {total_timesteps: 16, n_envs: 1, pretrain_epochs: 20, batch_size: 8, prefill: labels,
      critic_pretrain_steps: 50}
evaluate: {objects: unseen_paper, n_objects: 4, refine_rounds: 1,
           calibration: {folds: 3, levels: [0.8, 0.95], holdout_objects: 6}}
"""


def run(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("cli")
    (base / "tiny.yaml").write_text(TINY)
    out = base / "runs" / "tiny"
    run(str(ROOT / "train.py"), "--config", str(base / "tiny.yaml"), "--out", str(out),
        "--workers", "2", "--no-progress")
    return out


def test_train_writes_the_run_directory(tiny_run):
    for name in ("config.yaml", "learning_table.json", "labels.json", "table_curve.csv",
                 "learning_curve.png", "state.json", "sb3_model.zip",
                 "sb3_warm_start/sb3_meta.json"):
        assert (tiny_run / name).is_file(), name
    table = json.loads((tiny_run / "learning_table.json").read_text())
    assert table["schema_version"] == 1 and len(table["entries"]) == 6
    assert (tiny_run.parent / "oracle_cache").is_dir()


def test_same_config_and_seed_give_the_same_table(tiny_run, tmp_path):
    out = tmp_path / "again"
    run(str(ROOT / "train.py"), "--config", str(tiny_run / "config.yaml"), "--out", str(out),
        "--agents", "table", "--workers", "1", "--no-progress")
    assert (out / "learning_table.json").read_text() == \
        (tiny_run / "learning_table.json").read_text()


def test_evaluate_writes_results_and_report(tiny_run, tmp_path):
    out = tmp_path / "report"
    proc = run(str(ROOT / "evaluate.py"), "--run", str(tiny_run), "--out", str(out),
               "--workers", "2", "--no-progress")
    results = json.loads((out / "results.json").read_text())  # strict JSON: no NaN
    assert set(results) == set(RESULTS_SCHEMA)
    # Every method is scored or skipped with its reason; this track probes no friction.
    assert set(results["methods"]) | set(results["methods_skipped"]) == set(METHODS)
    assert set(results["methods_skipped"]) == {"coulomb_probed"}
    for name, r in results["methods"].items():
        assert set(r) == set(METHOD_FIELDS), name
        assert 0.0 <= r["success_ci95"][0] <= r["success_rate"] <= r["success_ci95"][1] <= 1.0
        assert r["n"] == results["counts"]["scored"]
    c = results["counts"]
    assert c["requested"] == 4 and c["scored"] + len(c["excluded"]) == c["requested"]
    assert results["methods"]["max_force"]["median_excess_force"] > 0.5
    assert "sb3_warm_start" in results["methods"]  # the policy before RL, beside after
    cal = results["calibration"]  # every learner calibrated, its reliability measured
    assert set(cal["learners"]) == {"table_interpolated", "supervised", "sb3", "sb3_warm_start"}
    assert cal["reliability"]["levels"] == [0.8, 0.95]
    for row in cal["reliability"]["learners"].values():
        assert len(row["success_rate"]) == 2 and row["n"] == c["scored"]
    assert results["provenance"]["commands"][0].startswith("python train.py")
    for name in ("per_object.csv", "report.md", "deformability.png", "commands.png",
                 "methods.png", "refinement.png", "shake.png", "dependence.png",
                 "reliability.png"):
        assert (out / name).is_file(), name
    assert "table_interpolated" in proc.stdout
    assert len((out / "per_object.csv").read_text().splitlines()) == c["requested"] + 1


def test_the_readme_shows_the_results_schema():
    assert schema_markdown() in (ROOT / "docs" / "results.md").read_text()


def test_evaluate_on_a_mesh_never_seen_in_training(tiny_run, tmp_path):
    out = tmp_path / "mesh"
    run(str(ROOT / "evaluate.py"), "--run", str(tiny_run), "--objects",
        str(OBJECTS_DIR / "mesh_test.yaml"), "--out", str(out), "--workers", "1",
        "--no-progress")
    results = json.loads((out / "results.json").read_text())
    assert results["counts"]["requested"] == 3
    assert "mesh" in (out / "per_object.csv").read_text()


@pytest.mark.slow
def test_an_objects_file_of_cones_evaluates_to_the_end(tiny_run, tmp_path):
    import trimesh

    cone = tmp_path / "cone.obj"
    trimesh.creation.cone(radius=0.02, height=0.05, sections=24).export(cone)
    rows = "\n".join(
        f"  - {{shape: mesh, mesh_path: cone.obj, size_m: [{w}, {w}, {h}], mass_kg: {m},"
        f" spring_stiffness_n_per_m: {k}, friction: 0.6}}"
        for w, h, m, k in [(0.04, 0.05, 0.08, 600.0), (0.05, 0.06, 0.12, 900.0),
                           (0.03, 0.04, 0.05, 400.0)])
    objects = tmp_path / "cones.yaml"
    objects.write_text("objects:\n" + rows + "\n")
    out = tmp_path / "cones"
    run(str(ROOT / "evaluate.py"), "--run", str(tiny_run), "--objects", str(objects),
        "--out", str(out), "--workers", "1", "--no-progress")
    results = json.loads((out / "results.json").read_text())
    assert results["counts"]["requested"] == 3
    assert len((out / "per_object.csv").read_text().splitlines()) == 4


def test_a_run_without_sb3_says_so(tiny_run, tmp_path):
    table_only = tmp_path / "runs" / "table"
    run(str(ROOT / "train.py"), "--config", str(tiny_run / "config.yaml"), "--out",
        str(table_only), "--agents", "table", "--workers", "1", "--no-progress",
        "--cache-dir", str(tiny_run.parent / "oracle_cache"))
    out = tmp_path / "report"
    proc = run(str(ROOT / "evaluate.py"), "--run", str(table_only), "--out", str(out),
               "--workers", "1", "--no-progress", "--n-objects", "2",
               "--cache-dir", str(tiny_run.parent / "oracle_cache"))
    results = json.loads((out / "results.json").read_text())
    assert "sb3" not in results["methods"] and "sb3_model.zip" in results["methods_skipped"]["sb3"]
    assert "sb3 not evaluated" in proc.stderr + proc.stdout


def test_files_get_the_usual_permissions(tiny_run):
    import os

    umask = os.umask(0)
    os.umask(umask)
    for name in ("labels.json", "learning_table.json", "config.yaml", "sb3_model.zip"):
        assert (tiny_run / name).stat().st_mode & 0o777 == 0o666 & ~umask, name
    assert not (tiny_run / "sb3_checkpoint").exists()


def test_bad_config_value_fails_naming_it(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(TINY.replace("n_train_objects: 6", "n_train_objects: -2"))
    proc = subprocess.run([sys.executable, str(ROOT / "train.py"), "--config", str(bad),
                           "--out", str(tmp_path / "r")], capture_output=True, text=True)
    assert proc.returncode != 0 and "n_train_objects=-2" in proc.stderr


def test_wilson_interval():
    lo, hi = wilson_interval(19, 20)
    assert lo == pytest.approx(0.7639, abs=1e-3) and hi == pytest.approx(0.9911, abs=1e-3)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0
