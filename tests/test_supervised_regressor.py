"""The supervised regressor: recovers an analytic law, deterministic, saves and loads exactly."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from softgrasp.agents.supervised_regressor import SupervisedRegressor, SupervisedSettings
from softgrasp.envs.labels.oracle_labels import OracleLabel
from softgrasp.envs.model.objects import ObjectSpec

NAMES = ("weight_n", "deformability_n_per_m", "damping_n_s_per_m", "extent_x_m", "friction")
SPEC = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 500.0)
# The analytic law: Coulomb's W/μ with a softness term, F* = C·W/μ·(1 + K/D); the travel at
# F* is that force over D (a linear spring, split between the two palms).
C, K = 0.55, 30.0
# A weak penalty: these labels are exact, unlike the oracle's 2%-bracketed ones.
EXACT = SupervisedSettings(weight_decay=1e-5, safety_margin=0.0)


def law_force_n(w: float, d: float, mu: float) -> float:
    return C * w / mu * (1.0 + K / d)


def make_labels(n: int, seed: int, shrink: float = 0.0) -> list[OracleLabel]:
    """n labels with weight 0.1–6 N, D 300–20000 N/m (log-uniform), μ 0.3–1.0; ``shrink``
    trims each log range at both ends by that fraction (held-out points inside the hull)."""
    rng = np.random.default_rng(seed)

    def draw(lo: float, hi: float) -> float:
        a, b = math.log(lo), math.log(hi)
        return math.exp(rng.uniform(a + shrink * (b - a), b - shrink * (b - a)))

    out = []
    for _ in range(n):
        o = np.array([draw(0.1, 6.0), draw(300.0, 2e4), 0.0, draw(0.03, 0.08),
                      draw(0.3, 1.0)], dtype=np.float32)
        w, d, mu = (float(o[i]) for i in (0, 1, 4))
        f = law_force_n(w, d, mu)
        out.append(OracleLabel(SPEC, o, f, f / d / 2, True, True, 5))
    return out


@pytest.fixture(scope="module")
def train_labels() -> list[OracleLabel]:
    return make_labels(120, seed=0)


@pytest.mark.parametrize("target", ["force", "travel"])
def test_recovers_an_analytic_law_on_held_out_points(train_labels, target):
    reg = SupervisedRegressor.fit(train_labels, NAMES, EXACT, target=target)
    held = make_labels(100, seed=1, shrink=0.1)
    truth = [lab.force_n if target == "force" else lab.palm_travel_m for lab in held]
    errors = [abs(reg.predict(lab.observation) / t - 1) for lab, t in zip(held, truth, strict=True)]
    assert max(errors) < 0.01


def test_safety_margin_scales_the_prediction(train_labels):
    plain = SupervisedRegressor.fit(train_labels, NAMES, SupervisedSettings(
        model="ridge", safety_margin=0.0))
    margin = SupervisedRegressor.fit(train_labels, NAMES, SupervisedSettings(
        model="ridge", safety_margin=0.1))
    o = train_labels[3].observation
    assert margin.predict(o) == pytest.approx(plain.predict(o) * 1.1, rel=1e-12)


def test_ridge_is_exact_on_a_law_linear_in_the_log_features():
    """F* = C·W/μ is linear in (log W, log μ) after the log(F*/W) target: ridge with no
    penalty recovers it to rounding."""
    labels = [OracleLabel(SPEC, lab.observation, C * float(lab.observation[0])
                          / float(lab.observation[4]), 1e-3, True, True, 5)
              for lab in make_labels(30, seed=2)]
    reg = SupervisedRegressor.fit(labels, NAMES, SupervisedSettings(
        model="ridge", weight_decay=0.0, safety_margin=0.0))
    for lab in make_labels(20, seed=3):
        o = lab.observation
        assert reg.predict(o) == pytest.approx(C * float(o[0]) / float(o[4]), rel=1e-9)


@pytest.mark.parametrize("model", ["mlp", "ridge"])
def test_same_seed_gives_bitwise_identical_predictions(train_labels, model):
    settings = SupervisedSettings(model=model, epochs=50, seed=7)
    a = SupervisedRegressor.fit(train_labels, NAMES, settings)
    b = SupervisedRegressor.fit(train_labels, NAMES, settings)
    obs = np.stack([lab.observation for lab in train_labels])
    assert a.predict_log(obs).tobytes() == b.predict_log(obs).tobytes()


def test_another_seed_gives_another_mlp(train_labels):
    obs = np.stack([lab.observation for lab in train_labels])
    a = SupervisedRegressor.fit(train_labels, NAMES, SupervisedSettings(epochs=20, seed=0))
    b = SupervisedRegressor.fit(train_labels, NAMES, SupervisedSettings(epochs=20, seed=1))
    assert not np.array_equal(a.predict_log(obs), b.predict_log(obs))


def test_fit_restores_torch_threads_and_determinism(train_labels):
    import torch

    threads = torch.get_num_threads()
    deterministic = torch.are_deterministic_algorithms_enabled()
    SupervisedRegressor.fit(train_labels, NAMES, SupervisedSettings(epochs=5))
    assert torch.get_num_threads() == threads
    assert torch.are_deterministic_algorithms_enabled() == deterministic


@pytest.mark.parametrize("model", ["mlp", "ridge"])
def test_save_load_round_trip_is_bitwise(tmp_path, train_labels, model):
    reg = SupervisedRegressor.fit(train_labels, NAMES,
                                  SupervisedSettings(model=model, epochs=50), target="travel")
    loaded = SupervisedRegressor.load(reg.save(tmp_path / "supervised.json"))
    assert loaded.target == "travel" and loaded.settings == reg.settings
    assert loaded.observation_names == NAMES
    for lab in train_labels[:20]:
        assert loaded.predict(lab.observation) == reg.predict(lab.observation)


def test_load_refuses_another_schema_or_file(tmp_path, train_labels):
    path = SupervisedRegressor.fit(train_labels, NAMES, SupervisedSettings(
        model="ridge")).save(tmp_path / "s.json")
    data = json.loads(path.read_text())
    data["schema_version"] = 99
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="schema_version=99"):
        SupervisedRegressor.load(path)
    path.write_text(json.dumps({"schema_version": 1, "entries": []}))  # a learning table's
    with pytest.raises(ValueError, match="not a supervised regressor"):
        SupervisedRegressor.load(path)
    path.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        SupervisedRegressor.load(path)


def test_load_refuses_mismatched_weights(tmp_path, train_labels):
    path = SupervisedRegressor.fit(train_labels, NAMES, SupervisedSettings(
        epochs=5)).save(tmp_path / "s.json")
    good = path.read_text()
    data = json.loads(good)
    for row in data["layers"][0]["weight"]:
        row.append(1.0)  # a sixth input
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="does not take 5 inputs"):
        SupervisedRegressor.load(path)
    data = json.loads(good)
    data["linear"].pop()
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="must have the 5 features"):
        SupervisedRegressor.load(path)
    data = json.loads(good)
    del data["target_stats"]
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="missing or mistypes 'target_stats'"):
        SupervisedRegressor.load(path)


@pytest.mark.parametrize("field, value", [
    ("epochs", 0), ("learning_rate", 0.0), ("weight_decay", -1.0), ("seed", -1),
    ("safety_margin", 1.5), ("log_floor", 0.0), ("hidden_sizes", ()), ("hidden_sizes", (8, 0)),
    ("model", "boosting"), ("optimizer", "sgd"), ("epochs", 2.5),
])
def test_bad_settings_fail_naming_the_field(field, value):
    with pytest.raises(ValueError, match=rf"SupervisedSettings\.{field}="):
        SupervisedSettings(**{field: value})


def test_unknown_settings_field_is_named():
    with pytest.raises(ValueError, match="hidden_size"):
        SupervisedSettings.from_dict({"hidden_size": [8]})


def test_features_must_be_observation_names(train_labels):
    with pytest.raises(ValueError, match="stiffness"):
        SupervisedRegressor.fit(train_labels, NAMES, SupervisedSettings(features=("stiffness",)))


def test_refuses_empty_and_infeasible_only_labels(train_labels):
    with pytest.raises(ValueError, match="none of the 0 oracle labels"):
        SupervisedRegressor.fit([], NAMES)
    infeasible = [OracleLabel(SPEC, lab.observation, math.inf, 0.0, False, True, 5)
                  for lab in train_labels[:4]]
    with pytest.raises(ValueError, match="none of the 4 oracle labels is feasible"):
        SupervisedRegressor.fit(infeasible, NAMES)


def test_infeasible_labels_are_left_out_of_the_fit(train_labels):
    settings = SupervisedSettings(model="ridge")
    infeasible = OracleLabel(SPEC, train_labels[0].observation, math.inf, 0.0, False, True, 5)
    a = SupervisedRegressor.fit(train_labels, NAMES, settings)
    b = SupervisedRegressor.fit([*train_labels, infeasible], NAMES, settings)
    o = train_labels[1].observation
    assert a.predict(o) == b.predict(o)


def test_travel_target_needs_a_travel():
    labels = [OracleLabel(SPEC, lab.observation, lab.force_n, 0.0, True, True, 5)
              for lab in make_labels(5, seed=4)]
    with pytest.raises(ValueError, match="palm_travel_m"):
        SupervisedRegressor.fit(labels, NAMES, target="travel")


def test_predict_checks_the_observation(train_labels):
    reg = SupervisedRegressor.fit(train_labels, NAMES, SupervisedSettings(model="ridge"))
    with pytest.raises(ValueError, match="4 entries"):
        reg.predict(np.ones(4))
    with pytest.raises(ValueError, match="not finite"):
        reg.predict(np.array([1.0, np.nan, 0.0, 0.05, 0.5]))
