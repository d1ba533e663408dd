"""What evaluate.py calibrates on: the held-out objects and the shape folds."""

from __future__ import annotations

import numpy as np

from softgrasp.agents.calibration import CalibrationSettings
from softgrasp.envs.model.families import load_family
from softgrasp.experiments.calibrated import _folds, holdout_specs


class _Label:
    def __init__(self, spec):
        self.spec = spec


def test_held_out_objects_are_seeded_and_none_of_the_training_draw() -> None:
    family = load_family("train_paper")
    settings = CalibrationSettings(holdout_objects=20)
    rng = np.random.default_rng(0)  # train.py's draw for seed 0
    training = {family.sample(rng).content_hash() for _ in range(200)}
    held = [s.content_hash() for s in holdout_specs(settings, family, 0)]
    assert held == [s.content_hash() for s in holdout_specs(settings, family, 0)]
    assert len(set(held)) == 20 and not set(held) & training
    assert held != [s.content_hash() for s in holdout_specs(settings, family, 1)]


def test_shape_folds_hold_out_each_training_shape() -> None:
    family = load_family("train_paper")
    rng = np.random.default_rng(3)
    labels = [_Label(family.sample(rng)) for _ in range(30)]
    folds, what = _folds(labels, CalibrationSettings(cross_validation="shape"))
    shapes = sorted({lab.spec.shape for lab in labels})
    assert len(folds) == len(shapes) > 1 and what.startswith("leave-one-shape-out")
    for fold in folds:
        assert len({labels[i].spec.shape for i in fold}) == 1
    folds, what = _folds(labels, CalibrationSettings(cross_validation="random", folds=5))
    assert len(folds) == 5 and sorted(np.concatenate(folds).tolist()) == list(range(30))
