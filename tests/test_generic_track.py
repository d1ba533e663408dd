"""The generic track's two configs (configs/generic.yaml, generic_curve.yaml): the same
labels under two keys, and the track end to end on a tiny size."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from softgrasp.envs.labels.oracle_labels import label_cache_key
from softgrasp.envs.model.families import load_family
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv
from softgrasp.experiments.config import load_config
from tests.test_tracks import TINY, run

ROOT = Path(__file__).resolve().parents[1]
LINEAR, CURVE = (load_config(ROOT / f"configs/{n}.yaml") for n in ("generic", "generic_curve"))
SLOPES = ("small_strain_deformability_n_per_m", "large_strain_deformability_n_per_m")


def test_the_two_keys_share_every_label_and_every_test_object():
    assert LINEAR.env_kwargs() == CURVE.env_kwargs()
    assert (LINEAR.oracle, LINEAR.evaluate, LINEAR.n_train_objects, LINEAR.seed) == (
        CURVE.oracle, CURVE.evaluate, CURVE.n_train_objects, CURVE.seed)
    env = SqueezeLiftEnv(**LINEAR.env_kwargs())
    spec = load_family(LINEAR.env.object_family).sample(np.random.default_rng(0))
    keys = [label_cache_key(spec, c.env_kwargs(), env.rig_setup, c.oracle.settings,
                            c.oracle.batch_size, rig_key="rig") for c in (LINEAR, CURVE)]
    assert keys[0] == keys[1]
    assert set(SLOPES) <= set(env.observation_names)
    # The keys differ in the two slopes alone; the linear regressor sees neither.
    assert set(CURVE.table.keys) - set(LINEAR.table.keys) == set(SLOPES)
    linear_features = LINEAR.supervised_settings().features
    assert linear_features and not set(SLOPES) & set(linear_features)
    assert CURVE.supervised_settings().features == ()
    env.close()


@pytest.mark.slow
def test_the_generic_track_runs_end_to_end_on_a_tiny_config(tmp_path):
    sets = [a for s in TINY for a in ("--set", s)]
    out, rep = tmp_path / "runs" / "generic", tmp_path / "reports" / "generic"
    run(str(ROOT / "train.py"), "--config", str(ROOT / "configs/generic.yaml"), "--out",
        str(out), "--workers", "2", "--no-progress", *sets)
    run(str(ROOT / "evaluate.py"), "--run", str(out), "--out", str(rep), "--no-progress")
    results = json.loads((rep / "results.json").read_text())
    assert results["counts"]["requested"] == 4 and results["control_mode"] == "displacement"
    for name in ("table_interpolated", "supervised", "sb3", "coulomb_baseline"):
        assert name in results["methods"], name
    labels = json.loads((out / "labels.json").read_text())
    assert all("curve_large_strain_n_per_m" in lab["probe"] for lab in labels if lab["probe"])
