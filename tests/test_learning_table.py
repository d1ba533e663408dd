"""The learning table: build, retrieve, refine recursively, save and load."""

from __future__ import annotations

import json

import numpy as np
import pytest

from softgrasp.agents.learning_table import LearningTable, TableSettings
from softgrasp.envs.labels.oracle_labels import OracleLabel
from softgrasp.envs.model.objects import ObjectSpec

NAMES = ("weight_n", "deformability_n_per_m", "damping_n_s_per_m", "extent_x_m",
         "extent_y_m", "extent_z_m", "probe_force_0_n", "probe_compression_m")
SPEC = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 500.0)


def obs(weight: float, d: float, width: float = 0.05) -> np.ndarray:
    return np.array([weight, d, 0.0, width, width, width, 1.0, 1e-3], dtype=np.float32)


def truth(weight: float, d: float) -> float:
    """A stand-in F*: proportional to weight, softer objects need a little more."""
    return weight * (1.0 + 200.0 / d)


def synthetic_labels(n: int, seed: int = 0) -> list[OracleLabel]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        w, d = rng.uniform(0.5, 3.0), float(np.exp(rng.uniform(np.log(500), np.log(5000))))
        out.append(OracleLabel(SPEC, obs(w, d), truth(w, d), truth(w, d) / d / 2, True, True, 7))
    return out


def test_exact_keys_retrieve_the_stored_force_with_margin():
    labels = synthetic_labels(30)
    table = LearningTable.build(labels, NAMES, TableSettings(safety_margin=0.1))
    for lab in labels[:5]:
        r = table.retrieve(lab.observation)
        assert r.force_n == pytest.approx(lab.force_n * 1.1, rel=1e-5)
        assert r.distances[0] == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("mode", ["nearest", "interpolate"])
def test_unseen_queries_land_near_the_truth(mode):
    table = LearningTable.build(synthetic_labels(200), NAMES,
                                TableSettings(mode=mode, safety_margin=0.0))
    rng = np.random.default_rng(1)
    errors = []
    for _ in range(100):
        w, d = rng.uniform(0.6, 2.9), float(np.exp(rng.uniform(np.log(600), np.log(4500))))
        errors.append(table.retrieve(obs(w, d)).force_n / truth(w, d) - 1)
    assert np.median(np.abs(errors)) < 0.05


def test_ratio_storage_generalizes_across_weight():
    labels = synthetic_labels(20)
    ratio = LearningTable.build(labels, NAMES, TableSettings(safety_margin=0.0))
    raw = LearningTable.build(labels, NAMES, TableSettings(safety_margin=0.0, store_ratio=False))
    q, f = obs(6.0, 2000.0), truth(6.0, 2000.0)  # three times heavier than any label
    assert abs(ratio.retrieve(q).force_n / f - 1) < abs(raw.retrieve(q).force_n / f - 1)


def test_hull_flag():
    table = LearningTable.build(synthetic_labels(50), NAMES)
    assert not table.retrieve(obs(1.5, 1500.0)).outside_hull
    assert table.retrieve(obs(30.0, 1500.0)).outside_hull


def test_recursive_refinement_converges_to_the_truth():
    """Grasps judged against the truth: a staircase on the table's own value."""
    table = LearningTable.build(synthetic_labels(40), NAMES,
                                TableSettings(safety_margin=0.0, mode="nearest"))
    q, f_star = obs(1.7, 1800.0), truth(1.7, 1800.0)
    i = table.retrieve(q).neighbours[0]
    table.value[i] *= 1.5  # a badly over-estimated entry
    table.lower[i] = 0.0
    for _ in range(200):
        cmd = table.retrieve(q).force_n
        table.update(q, cmd, "success" if cmd >= f_star else "dropped")
    final = table.retrieve(q).force_n
    assert f_star <= final * 1.0001 and final / f_star - 1 < 0.1


def test_failure_raises_and_far_objects_are_inserted():
    table = LearningTable.build(synthetic_labels(40), NAMES)
    q = obs(1.5, 1500.0)
    before = table.retrieve(q).force_n
    assert table.update(q, before, "slipped") == "raised"
    assert table.retrieve(q).force_n > before
    n = len(table)
    assert table.update(obs(40.0, 90000.0), 50.0, "success") == "inserted"
    assert len(table) == n + 1 and table.source[-1] == "refined"


def test_a_far_success_is_stored_without_a_second_margin():
    # The command that succeeded already carried the safety margin (it came from
    # retrieve): retrieving at the same keys must give that command back, not the command
    # times (1 + margin) again.
    table = LearningTable.build(synthetic_labels(40), NAMES, TableSettings(safety_margin=0.1))
    far = obs(40.0, 90000.0)
    assert table.update(far, 50.0, "success") == "inserted"
    assert table.retrieve(far).force_n == pytest.approx(50.0, rel=1e-9)


def test_save_load_round_trip(tmp_path):
    table = LearningTable.build(synthetic_labels(25), NAMES)
    path = table.save(tmp_path / "learning_table.json")
    data = json.loads(path.read_text())
    assert data["schema_version"] == 1 and data["units"]["force_n"] == "N"
    again = LearningTable.load(path)
    q = obs(1.2, 2500.0)
    assert again.retrieve(q) == table.retrieve(q)
    assert not list(tmp_path.glob(".*tmp"))  # the atomic write left no temporary file


def test_load_errors(tmp_path):
    table = LearningTable.build(synthetic_labels(10), NAMES)
    path = table.save(tmp_path / "t.json")
    data = json.loads(path.read_text())
    bad = tmp_path / "bad.json"
    bad.write_text(path.read_text()[:100])
    with pytest.raises(ValueError, match="not valid JSON"):
        LearningTable.load(bad)
    bad.write_text(json.dumps({**data, "schema_version": 99}))
    with pytest.raises(ValueError, match="schema_version=99"):
        LearningTable.load(bad)
    bad.write_text(json.dumps({**data, "key_names": ["weight_n"]}))
    with pytest.raises(ValueError, match="key_names"):
        LearningTable.load(bad)
    del data["entries"]
    bad.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="entries"):
        LearningTable.load(bad)
    with pytest.raises(ValueError, match="cannot be read"):
        LearningTable.load(tmp_path / "missing.json")


def test_mismatched_observations_and_settings_are_refused():
    table = LearningTable.build(synthetic_labels(10), NAMES)
    with pytest.raises(ValueError, match="entries but the table"):
        table.retrieve(np.ones(3))
    with pytest.raises(ValueError, match="not in the observation names"):
        LearningTable(TableSettings(keys=("friction",)), NAMES)
    with pytest.raises(ValueError, match="TableSettings.mode"):
        TableSettings(mode="magic")
    with pytest.raises(ValueError, match="no feasible"):
        LearningTable.build([], NAMES)


def test_an_empty_table_takes_its_first_grasp_as_an_entry():
    table = LearningTable(TableSettings(), NAMES)
    assert table.update(obs(1.5, 1500.0), 2.0, "success") == "inserted"
    assert len(table) == 1 and table.retrieve(obs(1.5, 1500.0)).force_n == pytest.approx(2.0)
