"""Scoring, recursive refinement and the experiment config, without a physics engine."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softgrasp.agents.learning_table import LearningTable, TableSettings
from softgrasp.envs.rig.trial import GraspOutcome
from softgrasp.experiments.config import TrainConfig, apply_overrides, from_dict, load_config
from softgrasp.experiments.scoring import recursive_refinement, score, wilson_interval
from tests.test_learning_table import NAMES, synthetic_labels


def outcome(kind: str, command: float) -> GraspOutcome:
    return GraspOutcome(kind, command, "force", command, 0.001, 0.05, 0.02, 0.0, 1.0)


# -- score ---------------------------------------------------------------------------------
def test_score_counts_rates_and_excess_over_successes_only():
    outs = [outcome("success", 1.1), outcome("success", 2.4), outcome("slipped", 0.5),
            outcome("crushed", 9.0)]
    oracle = [1.0, 2.0, 1.0, 1.0]
    s = score(outs, oracle, [0.001, 0.003, 0.002, 0.004])
    assert s["n"] == 4
    assert s["success_rate"] == 0.5
    assert s["slip_rate"] == 0.25 and s["crush_rate"] == 0.25 and s["drop_rate"] == 0.0
    assert s["median_excess_force"] == pytest.approx(np.median([0.1, 0.2]))
    assert s["p90_excess_force"] == pytest.approx(np.percentile([0.1, 0.2], 90))
    assert s["decision_time_s"] == pytest.approx(0.0025)
    assert s["success_ci95"] == list(wilson_interval(2, 4))


def test_score_without_successes_has_no_excess():
    s = score([outcome("dropped", 1.0)], [2.0], [0.0])
    assert s["success_rate"] == 0.0 and s["median_excess_force"] is None
    assert s["drop_rate"] == 1.0


def test_wilson_interval_matches_known_values():
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0


# -- recursive refinement --------------------------------------------------------------------
def test_recursive_refinement_scores_every_round_and_refines_between():
    labels = synthetic_labels(12, seed=3)
    table = LearningTable.build(synthetic_labels(40), NAMES, TableSettings(safety_margin=0.0))
    before = table.value.copy()

    class JudgeRig:
        """Stands in for a RigSetup: a grasp succeeds iff the command reaches F*."""

        calls = 0

        def grasp_trials(self, spec, commands, control_mode="force"):
            lab = labels[self.calls % len(labels)]  # the stream's order, round after round
            self.calls += 1
            c = float(commands[0])
            return [outcome("success" if c >= lab.force_n else "slipped", c)]

    rig = JudgeRig()
    outs, times, curve = recursive_refinement(table, labels, rig, rounds=2, progress=False)
    assert [row["round"] for row in curve] == [0, 1, 2]
    assert rig.calls == 3 * len(labels)
    assert len(outs) == len(times) == len(labels)
    assert not np.array_equal(table.value[: len(before)], before)  # the table was refined
    for row in curve:
        assert 0.0 <= row["success_rate"] <= 1.0 and row["n"] == len(labels)


# -- config ----------------------------------------------------------------------------------
def test_overrides_set_nested_values_parsed_as_yaml():
    data = apply_overrides({"sb3": {"n_envs": 2}}, ["sb3.total_timesteps=500", "seed=3",
                                                     "table.keys=[weight_n]"])
    assert data == {"sb3": {"n_envs": 2, "total_timesteps": 500}, "seed": 3,
                    "table": {"keys": ["weight_n"]}}


@pytest.mark.parametrize("item, message", [("seed", "key=value"),
                                           ("seed.x=1", "not a section")])
def test_bad_overrides_name_the_problem(item, message):
    with pytest.raises(ValueError, match=message):
        apply_overrides({"seed": 0}, [item])


def test_config_builds_typed_sections_and_names_bad_fields(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("seed: 4\nenv: {backend: particles, max_force_n: 12}\n")
    cfg = load_config(path, ["trial.hold_s=0.1"])
    assert isinstance(cfg, TrainConfig) and cfg.seed == 4
    assert cfg.env.max_force_n == 12.0 and isinstance(cfg.env.max_force_n, float)
    assert cfg.trial.hold_s == 0.1
    with pytest.raises(ValueError, match=r"unknown setting\(s\) \['bogus'\] in env"):
        from_dict(TrainConfig, {"env": {"bogus": 1}})
    with pytest.raises(ValueError, match="trial.*hold_s"):
        load_config(path, ["trial.hold_s=-1"])
    with pytest.raises(ValueError, match="n_train_objects"):
        from_dict(TrainConfig, {"n_train_objects": 0})
    assert math.isfinite(cfg.oracle.settings.max_force_n)
