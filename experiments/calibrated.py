"""The calibrated learners of an evaluation: each learner's margin from held-out
training-family objects, its reliability across nominal levels, and its online coverage on
the test stream.

Every learner the run holds (the table, the supervised regressor, SB3's policy after RL and
before it, its warm start) has its margin-free prediction F̂ calibrated
(:mod:`softgrasp.agents.calibration`) on scores of objects that did not fit it:

- the table and the supervised regressor: cross-validation on the training labels, each
  training shape (``cross_validation: shape``) or each of ``folds`` seeded folds predicted
  by a table or a regressor built from the rest;
- SB3 and its warm start: ``holdout_objects`` fresh objects of the training family,
  labelled by the oracle at evaluation. The warm start fitted the training labels, so their
  scores would be in-sample and optimistic, and retraining SB3 once per fold would cost the
  run's whole RL budget each time. With ``holdout_objects: 0`` the training labels are used,
  and ``calibration_set`` says so.

Difficulty (σ(x)) is learner-independent: the table's standardized log keys, whether the
object lies outside the hull of the keys that predicted it, and the probe's misfit.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from softgrasp.agents.calibration import (
    CalibrationSettings,
    ConformalMargin,
    Difficulty,
    choose_method,
    score_folds,
)
from softgrasp.agents.learning_table import LearningTable
from softgrasp.agents.online_coverage import AdaptiveCoverage, choose_rate
from softgrasp.envs.labels.oracle_labels import OracleLabel, feasible
from softgrasp.envs.rig.setup import RigSetup
from softgrasp.envs.rig.trial import GraspOutcome
from softgrasp.experiments.config import to_dict
from softgrasp.experiments.scoring import CALIBRATED_ROWS, _lost_pass

Predictor = Callable[[np.ndarray], float]
_R2 = "deformability_r_squared"
SB3_SET = ("the policy's own predictions of the {n} training labels (in-sample: its warm start"
           " fitted them)")
HOLDOUT_SET = "{n} fresh objects of the training family {family}, held out from training"


class TooFewLabels(ValueError):
    """The run has too few feasible training labels to calibrate on (the rows are then
    skipped, with this message as the reason)."""


@dataclass
class Calibrated:
    """One learner's margin-free predictor and its calibrated margin."""

    name: str
    """The base row in results' methods (``table_interpolated``, ``supervised``, ``sb3``)."""
    predict: Predictor
    margin: ConformalMargin
    rate: float
    info: dict[str, Any]


def _target(lab: OracleLabel, travel: bool) -> float:
    return lab.palm_travel_m if travel else lab.force_n


def _usable(labels: Sequence[OracleLabel], travel: bool) -> list[OracleLabel]:
    """The labels a margin can be calibrated on: feasible, with a positive target."""
    return [lab for lab in feasible(labels) if _target(lab, travel) > 0]


def _misfit(lab: OracleLabel) -> float:
    r2 = (lab.probe or {}).get(_R2)
    return 1.0 - float(r2) if isinstance(r2, (int, float)) and math.isfinite(r2) else 0.0


def test_difficulty(table: LearningTable, labels: Sequence[OracleLabel]) -> Difficulty:
    """σ(x)'s inputs for test objects: the full table's keys and hull."""
    keys = np.stack([table.normalized_keys(lab.observation) for lab in labels])
    outside = [table.retrieve(lab.observation).outside_hull for lab in labels]
    return Difficulty(keys, np.array(outside, dtype=float),
                      np.array([_misfit(lab) for lab in labels]))


def _folds(labels: Sequence[OracleLabel], settings: CalibrationSettings
           ) -> tuple[list[np.ndarray], str]:
    """The held-out folds and what they are, in words."""
    n = len(labels)
    shapes = [lab.spec.shape for lab in labels]
    names = sorted(set(shapes))
    by_shape = settings.cross_validation == "shape" and len(names) > 1
    folds = score_folds(n, settings.folds, settings.seed, shapes if by_shape else None)
    if by_shape:
        return folds, (f"leave-one-shape-out cross-validation ({', '.join(names)}) on {n}"
                       " training labels")
    return folds, f"{len(folds)}-fold cross-validation on {n} training labels"


def check_enough(settings: CalibrationSettings, train_labels: Sequence[OracleLabel],
                 travel: bool) -> list[OracleLabel]:
    """The training labels calibration uses; :class:`TooFewLabels` when there are too few
    (checked before any held-out object is labelled for nothing)."""
    labels = _usable(train_labels, travel)
    if len(labels) < 2 * settings.folds:
        raise TooFewLabels(f"calibration needs at least {2 * settings.folds} feasible training"
                           f" labels ({settings.folds} folds of 2); the run has {len(labels)}")
    return labels


def build_calibrated(settings: CalibrationSettings, table: LearningTable,
                     train_labels: Sequence[OracleLabel], travel: bool,
                     supervised: Any = None, sb3: Any = None,
                     holdout: Sequence[OracleLabel] = (), family: str = "",
                     sb3_warm_start: Any = None) -> list[Calibrated]:
    """Every learner of the run with its margin, method and online step chosen on
    training-family objects alone (SB3's on ``holdout`` where there are any)."""
    labels = check_enough(settings, train_labels, travel)
    y = np.array([_target(lab, travel) for lab in labels])
    base_table = _margin_free(table)
    pick = (lambda r: r.palm_travel_m) if travel else (lambda r: r.force_n)
    folds, cv_set = _folds(labels, settings)
    cv_table, outside = np.zeros(len(labels)), np.zeros(len(labels))
    cv_sup = np.zeros(len(labels))
    for test in folds:
        train = [labels[i] for i in np.setdiff1d(np.arange(len(labels)), test)]
        fold_table = LearningTable.build(train, table.observation_names, base_table.settings)
        for i in test:
            got = fold_table.retrieve(labels[i].observation)
            cv_table[i], outside[i] = pick(got), float(got.outside_hull)
        if supervised is not None:
            from softgrasp.agents.supervised_regressor import SupervisedRegressor

            reg = SupervisedRegressor.fit(train, supervised.observation_names,
                                          supervised.settings, supervised.target)
            cv_sup[test] = [_without_margin(reg)(labels[i].observation) for i in test]
    keys = np.stack([table.normalized_keys(lab.observation) for lab in labels])
    difficulty = Difficulty(keys, outside, np.array([_misfit(lab) for lab in labels]))
    crush = None
    if settings.crush_side and not travel:
        crush_n = np.array([lab.crush_force_n for lab in labels])
        crush = crush_n if np.any(np.isfinite(crush_n)) else None
    shapes = [lab.spec.shape for lab in labels]
    n = len(labels)
    plan: list[tuple[str, Predictor, np.ndarray, str]] = [
        ("table_interpolated", lambda o: pick(base_table.retrieve(o)), cv_table, cv_set)]
    if supervised is not None:
        plan.append(("supervised", _without_margin(supervised), cv_sup, cv_set))
    sets = {"table_interpolated": (labels, y, difficulty, crush, shapes)}
    if supervised is not None:
        sets["supervised"] = sets["table_interpolated"]
    held = _usable(holdout, travel)
    policies = {"sb3": sb3, "sb3_warm_start": sb3_warm_start}
    for name, policy in ((k, v) for k, v in policies.items() if v is not None):
        if len(held) >= 2 * settings.folds:  # fresh objects: out of sample for the policy
            pred = np.array([float(policy.predict(lab.observation)) for lab in held])
            plan.append((name, policy.predict, pred,
                         HOLDOUT_SET.format(n=len(held), family=family)))
            crush_h = np.array([lab.crush_force_n for lab in held])
            sets[name] = (held, np.array([_target(lab, travel) for lab in held]),
                          test_difficulty(table, held),
                          crush_h if crush is not None and np.any(np.isfinite(crush_h))
                          else None, [lab.spec.shape for lab in held])
        else:
            pred = np.array([float(policy.predict(lab.observation)) for lab in labels])
            plan.append((name, policy.predict, pred, SB3_SET.format(n=n)))
            sets[name] = sets["table_interpolated"]
    out = []
    for name, predict, pred, described in plan:
        _, y, difficulty, crush, shapes = sets[name]
        groups = shapes if settings.cross_validation == "shape" else None
        scores = np.log(y / np.maximum(pred, 1e-12))
        method, cv = choose_method(settings, scores, difficulty, groups)
        crush_scores = None if crush is None else np.log(crush / np.maximum(pred, 1e-12))
        margin = ConformalMargin.fit(method, scores, difficulty, crush_scores,
                                     settings.neighbours)
        rate, streams = choose_rate(settings, method, scores, difficulty, shapes)
        info = {"calibration_set": described, **margin.describe(),
                "cv_success": cv[method]["cv_success"],
                "cv_median_excess": cv[method]["cv_median_excess"], "cv": cv,
                "rate": rate, "rate_streams": streams,
                "rate_chosen_on": "the calibration objects, each training shape streamed in"
                                  " turn with the margin calibrated on the other shapes"}
        out.append(Calibrated(name, predict, margin, rate, info))
    return out


def _margin_free(table: LearningTable) -> LearningTable:
    t = copy.deepcopy(table)
    t.settings = replace(t.settings, safety_margin=0.0, mode="interpolate")
    return t


def _without_margin(reg: Any) -> Predictor:
    scale = 1.0 + reg.settings.safety_margin
    return lambda o: reg.predict(o) / scale


def predictions(learners: Sequence[Calibrated], labels: Sequence[OracleLabel]
                ) -> dict[str, np.ndarray]:
    """Each learner's margin-free prediction of every test object."""
    return {c.name: np.array([float(c.predict(lab.observation)) for lab in labels])
            for c in learners}


def offline_commands(learners: Sequence[Calibrated], base: dict[str, np.ndarray],
                     difficulty: Difficulty, level: float, command_max: float
                     ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """At nominal ``level``: per learner, the commands and where the window is too narrow."""
    out = {}
    for c in learners:
        b = c.margin.bound(difficulty, level)
        out[c.name] = (np.clip(base[c.name] * b.factor, 0.0, command_max),
                       b.window_too_narrow)
    return out


def online_stream(learners: Sequence[Calibrated], base: dict[str, np.ndarray],
                  difficulty: Difficulty, labels: Sequence[OracleLabel], rig: RigSetup,
                  alpha: float, command_max: float, control_mode: str, progress: bool = True
                  ) -> tuple[dict[str, list[GraspOutcome]], dict[str, list[float]],
                             dict[str, AdaptiveCoverage]]:
    """Adaptive coverage for every learner over the test stream, prequentially: object t
    is grasped with each learner's level as it stood after objects 0..t-1 (one batched
    trial per object carries every learner's command)."""
    from tqdm.auto import tqdm

    states = {c.name: AdaptiveCoverage(c.margin, alpha, c.rate) for c in learners}
    outcomes: dict[str, list[GraspOutcome]] = {c.name: [] for c in learners}
    times: dict[str, list[float]] = {c.name: [] for c in learners}
    for t, lab in enumerate(tqdm(labels, desc="online coverage", disable=not progress)):
        cmds = []
        for c in learners:
            t0 = time.perf_counter()
            b = states[c.name].bound(difficulty.subset(np.array([t])))
            cmds.append(float(np.clip(base[c.name][t] * b.factor[0], 0.0, command_max)))
            times[c.name].append(time.perf_counter() - t0)
        got = rig.grasp_trials(lab.spec, cmds, control_mode)
        for c, res in zip(learners, got, strict=True):
            outcomes[c.name].append(res)
            states[c.name].update(res.outcome)
    return outcomes, times, states


ROWS = CALIBRATED_ROWS


@dataclass
class CalibratedRun:
    """The calibrated learners of one evaluation and their commands at 1 - α."""

    settings: CalibrationSettings
    learners: list[Calibrated]
    base: dict[str, np.ndarray]
    difficulty: Difficulty
    commands: dict[str, list[float]]
    """Row name -> command per test object at 1 - α (offline)."""
    times: dict[str, list[float]]
    narrow: dict[str, np.ndarray]


def prepare(settings: CalibrationSettings, table: LearningTable,
            train_labels: Sequence[OracleLabel], labels: Sequence[OracleLabel], travel: bool,
            command_max: float, supervised: Any = None, sb3: Any = None,
            holdout: Sequence[OracleLabel] = (), family: str = "",
            sb3_warm_start: Any = None) -> CalibratedRun:
    """Calibrate every learner on training-family objects; its commands for the test
    objects."""
    learners = build_calibrated(settings, table, train_labels, travel, supervised, sb3,
                                holdout, family, sb3_warm_start)
    t0 = time.perf_counter()
    difficulty = test_difficulty(table, labels)
    base = predictions(learners, labels)
    at = offline_commands(learners, base, difficulty, 1.0 - settings.alpha, command_max)
    per_object = (time.perf_counter() - t0) / max(len(labels), 1)
    commands = {ROWS[n][0]: [float(c) for c in cmds] for n, (cmds, _) in at.items()}
    times = {row: [per_object] * len(labels) for row in commands}
    return CalibratedRun(settings, learners, base, difficulty, commands, times,
                         {n: narrow for n, (_, narrow) in at.items()})


def _grasp_pass(rig: RigSetup, job: tuple) -> list[GraspOutcome]:
    return rig.grasp_trials(job[0], job[1], job[2])


def _lost(job: tuple, exc: BaseException) -> list[GraspOutcome]:
    return _lost_pass(job, exc)[0]  # a lost worker's trials count as diverged, as scoring's


def reliability(run: CalibratedRun, labels: Sequence[OracleLabel], rig: RigSetup,
                control_mode: str, command_max: float, at_alpha: dict[str, dict],
                workers: int, progress: bool, executor: Any) -> dict[str, Any]:
    """Success, median excess and crush share of every learner at every nominal level, from
    real grasp trials (one batched pass per object); the level 1 - α is the offline row's
    own trials, ``at_alpha`` (row name -> its score)."""
    from softgrasp.envs.labels.parallel import map_jobs
    from softgrasp.experiments.scoring import score

    level_alpha = 1.0 - run.settings.alpha
    levels = sorted(set(run.settings.levels) | {level_alpha})
    others = [lv for lv in levels if not math.isclose(lv, level_alpha)]
    cmds = {lv: offline_commands(run.learners, run.base, run.difficulty, lv, command_max)
            for lv in others}
    order = [(c.name, lv) for lv in others for c in run.learners]
    jobs = [(lab.spec, tuple(float(cmds[lv][name][0][i]) for name, lv in order), control_mode)
            for i, lab in enumerate(labels)]
    got = map_jobs(_grasp_pass, jobs, workers, progress, "reliability trials",
                   executor=executor, shared=rig, on_failure=_lost) if order else []
    oracle = [lab.force_n for lab in labels]
    zero = [0.0] * len(labels)
    out: dict[str, Any] = {"levels": levels, "learners": {}}
    for c in run.learners:
        rows = []
        for lv in levels:
            if lv in others:
                j = order.index((c.name, lv))
                rows.append(score([got[i][j] for i in range(len(labels))], oracle, zero))
            else:
                rows.append(at_alpha[ROWS[c.name][0]])
        out["learners"][c.name] = {
            "n": len(labels),
            "success_rate": [r["success_rate"] for r in rows],
            "median_excess_force": [r["median_excess_force"] for r in rows],
            "crush_rate": [r["crush_rate"] for r in rows]}
    return out


def summary(run: CalibratedRun, states: dict[str, AdaptiveCoverage]) -> dict[str, Any]:
    """results.json's ``calibration`` block, less the reliability."""
    learners = {}
    for c in run.learners:
        s = states.get(c.name)
        learners[c.name] = {**c.info, "window_too_narrow": int(np.sum(run.narrow[c.name])),
                            "online_final_alpha": None if s is None else s.alpha_t,
                            "online_final_crush_alpha": None if s is None else s.crush_alpha_t}
    return {"alpha": run.settings.alpha, "settings": to_dict(run.settings),
            "rows": {c.name: list(ROWS[c.name]) for c in run.learners}, "learners": learners}


def holdout_specs(settings: CalibrationSettings, family: Any, run_seed: int) -> list:
    """The fresh training-family objects SB3 is calibrated on: drawn from the family with
    their own stream of the run's seed, so they are none of the training objects."""
    rng = np.random.default_rng((run_seed, settings.seed, HOLDOUT_STREAM))
    return [family.sample(rng) for _ in range(settings.holdout_objects)]


HOLDOUT_STREAM = 0xCA1
"""Tags the held-out objects' random stream apart from the training draw's (seed alone)."""
