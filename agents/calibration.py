"""A grasp force with a guarantee: a conformal margin on any force predictor.

A predictor (the learning table, the supervised regressor, SB3's policy) answers F̂ for an
object. On held-out training labels the score s = log(F*/F̂) says how far the true minimum
force lay above the answer. Split conformal prediction turns the scores into a margin: with
q the ⌈(n+1)(1-α)⌉-th smallest of n exchangeable scores, F = F̂ · exp(q) lifts a new
object with probability at least 1 - α (Vovk et al. 2005; Lei et al. 2018).

The locally weighted form (Papadopoulos et al. 2008) normalizes each score by the object's
difficulty σ(x) and commands F = F̂ · exp(m + q σ(x)), m the scores' median: a tight margin
where labels are dense and agree, a wide one where they do not. σ is a non-negative mix,
fitted by non-negative least squares to the calibration scores' spread, of

- the spread |s - m| of the k nearest calibration labels (in the table's standardized log
  keys) and their mean distance: how well the neighbourhood is known;
- whether the object lies outside the hull of the training keys;
- the probe's misfit 1 - R² of force against displacement: how well D was measured.

The crush side is the same construction on c = log(F_crush/F̂) with the lower quantile:
F stays below F̂ · exp(m_c + q_c σ(x)) with the same confidence. Where the lift bound lies
above the crush bound the window is too narrow for the confidence asked, and the caller is
told so (``Bound.window_too_narrow``) instead of being handed a force that pretends.

Why not crepes, MAPIE or puncc: crepes imports scikit-learn and pandas for a quantile (and
does not declare scikit-learn), MAPIE and puncc wrap scikit-learn estimators, which none of
these predictors is; none adapts to a stream that reports only success or failure, which is
what a grasp returns (:mod:`softgrasp.agents.online_coverage`). The arithmetic is a sort and
an NNLS fit, tested here against coverage known exactly (tests/test_calibration.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import nnls

from softgrasp.envs.util.validation import Bounds, check_choice, check_range, check_sequence

METHODS = ("split", "local", "auto")
""""auto" picks split or local by cross-validation on the calibration scores themselves."""
CROSS_VALIDATIONS = ("random", "shape")
DIFFICULTY_TERMS = ("constant", "neighbour_spread", "neighbour_distance", "outside_hull",
                    "probe_misfit")
_SIGMA_FLOOR = 0.25
"""σ(x) is at least this share of the calibration objects' median σ: a neighbourhood whose
labels happen to agree is not proof that a new object will."""
_TINY = 1e-12
_ROUNDING = 1e-9
"""(n+1)·level is an integer more often than float arithmetic says: 20 · (1 - 0.9) is not 2."""


@dataclass(frozen=True)
class CalibrationSettings:
    """How a learner's margin is calibrated and adapted (``evaluate.calibration`` in a config)."""

    alpha: float = 0.05
    """Target failure share: a calibrated force lifts 1 - α of objects."""
    method: str = "auto"
    """"split" (one margin), "local" (σ(x)-weighted) or "auto" (the one with the smaller
    cross-validated excess among those that cover 1 - α on the training labels)."""
    folds: int = 5
    """Folds of the cross-validation that makes held-out predictions of the training labels."""
    cross_validation: str = "shape"
    """"random": ``folds`` seeded folds; "shape": each training shape is held out in turn and
    predicted from the others, as unseen shapes are at test time (random folds where the
    training labels hold a single shape)."""
    neighbours: int = 8
    """k of the neighbourhood spread and distance in σ(x)."""
    rates: tuple[float, ...] = (0.005, 0.01, 0.02, 0.05)
    """Step sizes γ of adaptive conformal inference tried on a shape-shifted training stream;
    the chosen one adapts the confidence at run time (0 would make the online row the
    offline one)."""
    levels: tuple[float, ...] = (0.8, 0.85, 0.9, 0.95, 0.99)
    """Nominal levels 1 - α of the reliability diagram."""
    crush_side: bool = True
    """Keep the force below the predicted crush bound too, where labels carry one."""
    holdout_objects: int = 60
    """Fresh training-family objects labelled at evaluation for the learners whose own
    training labels are in-sample (SB3: its warm start fitted them); 0: calibrate SB3
    in-sample, which is optimistic."""
    seed: int = 0
    """Seeds the folds, the training stream's order and the held-out objects (with the
    run's own seed)."""

    def __post_init__(self) -> None:
        check_range("CalibrationSettings.alpha", self.alpha, Bounds(0.0, 0.5, False, True))
        check_choice("CalibrationSettings.method", self.method, METHODS)
        check_range("CalibrationSettings.folds", self.folds, Bounds(2, 100, integer=True))
        check_choice("CalibrationSettings.cross_validation", self.cross_validation,
                     CROSS_VALIDATIONS)
        check_range("CalibrationSettings.neighbours", self.neighbours,
                    Bounds(1, 1000, integer=True))
        object.__setattr__(self, "rates", check_sequence(
            "CalibrationSettings.rates", self.rates, Bounds(0.0, 0.5), "step sizes"))
        object.__setattr__(self, "levels", check_sequence(
            "CalibrationSettings.levels", self.levels, Bounds(0.5, 1.0, True, False), "levels"))
        check_range("CalibrationSettings.holdout_objects", self.holdout_objects,
                    Bounds(0, 10**5, integer=True))
        check_range("CalibrationSettings.seed", self.seed, Bounds(0, 2**32 - 1, integer=True))


@dataclass(frozen=True)
class Difficulty:
    """What σ(x) is made of, for a batch of objects."""

    keys: np.ndarray
    """(n, d) standardized log keys (the learning table's)."""
    outside_hull: np.ndarray
    """(n,) 1.0 where outside the training keys' hull."""
    probe_misfit: np.ndarray
    """(n,) 1 - R² of the deformability fit, in [0, 1]."""

    def __post_init__(self) -> None:
        keys = np.atleast_2d(np.asarray(self.keys, dtype=float))
        object.__setattr__(self, "keys", keys)
        for name in ("outside_hull", "probe_misfit"):
            v = np.clip(np.asarray(getattr(self, name), dtype=float).reshape(-1), 0.0, 1.0)
            if len(v) != len(keys):
                raise ValueError(f"Difficulty.{name} has {len(v)} entries for {len(keys)} keys")
            object.__setattr__(self, name, v)

    def __len__(self) -> int:
        return len(self.keys)

    def subset(self, idx: np.ndarray) -> Difficulty:
        return Difficulty(self.keys[idx], self.outside_hull[idx], self.probe_misfit[idx])


@dataclass(frozen=True)
class Bound:
    """A calibrated force for a batch: ``force`` = F̂ · ``factor``."""

    factor: np.ndarray
    """exp(m + q σ(x)): the calibrated force over the prediction."""
    crush_factor: np.ndarray
    """The crush bound over the prediction (inf: no crush side)."""

    @property
    def window_too_narrow(self) -> np.ndarray:
        """True where the lift bound lies above the crush bound at the confidence asked."""
        return self.factor > self.crush_factor


def upper_quantile(scores: np.ndarray, level: float) -> float:
    """The ⌈(n+1)·level⌉-th smallest score; beyond n, the largest. n scores certify no level
    above n/(n+1) (``ConformalMargin.describe``'s ``certified_up_to``); the conformal answer
    there would be an unbounded force, the rig's largest, which crushes what the largest
    score would have lifted, so the largest score is the best force on offer."""
    a = np.sort(np.asarray(scores, dtype=float))
    if len(a) == 0:
        raise ValueError("no calibration score")
    k = math.ceil((len(a) + 1) * level - _ROUNDING)
    return float(a[min(max(k, 1), len(a)) - 1])


def lower_quantile(scores: np.ndarray, level: float) -> float:
    """The ⌊(n+1)(1-level)⌋-th smallest score: the lower bound at ``level`` (-inf where n is
    too small to certify it)."""
    a = np.sort(np.asarray(scores, dtype=float))
    k = math.floor((len(a) + 1) * (1.0 - level) + _ROUNDING)
    return float(a[k - 1]) if k >= 1 else -math.inf


@dataclass
class ConformalMargin:
    """Calibration scores and the σ(x) model fitted to them."""

    method: str
    scores: np.ndarray
    """log(F*/F̂) of the calibration labels."""
    difficulty: Difficulty
    crush_scores: np.ndarray | None = None
    """log(F_crush/F̂) (inf where no crush was found); None: no crush side."""
    neighbours: int = 8
    weights: np.ndarray = field(default_factory=lambda: np.zeros(len(DIFFICULTY_TERMS)))
    location: float = 0.0
    crush_location: float = 0.0
    sigma_floor: float = 1.0
    normalized: np.ndarray = field(default_factory=lambda: np.zeros(0))
    term_range: tuple[np.ndarray, np.ndarray] | None = None
    crush_normalized: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @classmethod
    def fit(cls, method: str, scores: np.ndarray, difficulty: Difficulty,
            crush_scores: np.ndarray | None = None, neighbours: int = 8) -> ConformalMargin:
        """Calibrate on ``scores`` (one per object of ``difficulty``)."""
        check_choice("method", method, ("split", "local"))
        s = np.asarray(scores, dtype=float).reshape(-1)
        if len(s) != len(difficulty) or len(s) < 2 or not np.all(np.isfinite(s)):
            raise ValueError(f"calibration needs >= 2 finite scores, one per object; got {len(s)}"
                             f" for {len(difficulty)} objects")
        crush = None if crush_scores is None else np.asarray(crush_scores, dtype=float)
        self = cls(method, s, difficulty, crush, neighbours)
        self.location = float(np.median(s))
        if crush is not None and np.any(np.isfinite(crush)):
            self.crush_location = float(np.median(crush[np.isfinite(crush)]))
        self.weights = np.zeros(len(DIFFICULTY_TERMS))
        self.weights[0] = 1.0
        self.sigma_floor = 1.0
        if method == "local":
            terms = self._terms(difficulty, exclude_self=True)
            w, _ = nnls(terms, np.abs(s - self.location))
            if np.all(w <= _TINY):  # nothing to weight by: the split margin
                w = np.eye(len(DIFFICULTY_TERMS))[0]
            self.weights = w
            raw = terms @ w
            self.sigma_floor = max(_SIGMA_FLOOR * float(np.median(raw)), 1e-3)
            sigma = np.maximum(raw, self.sigma_floor)  # what sigma() gives, from these terms
        else:
            sigma = np.ones(len(s))
        self.normalized = (s - self.location) / sigma
        if crush is not None:
            self.crush_normalized = (crush - self.crush_location) / sigma
        return self

    def _terms(self, d: Difficulty, exclude_self: bool = False) -> np.ndarray:
        """(n, terms) matrix of :data:`DIFFICULTY_TERMS` for ``d``."""
        dist = np.linalg.norm(d.keys[:, None, :] - self.difficulty.keys[None, :, :], axis=2)
        if exclude_self:  # a calibration object is not its own neighbour
            np.fill_diagonal(dist, np.inf)
        k = min(self.neighbours, len(self.scores) - int(exclude_self))
        idx = np.argsort(dist, axis=1, kind="stable")[:, :k]
        near = np.take_along_axis(dist, idx, axis=1)
        spread = np.abs(self.scores[idx] - np.median(self.scores)).mean(axis=1)
        terms = np.column_stack([np.ones(len(d)), spread, near.mean(axis=1), d.outside_hull,
                                 d.probe_misfit])
        if self.term_range is None:  # the calibration objects' own: they set the range
            self.term_range = (terms.min(axis=0), terms.max(axis=0))
        # σ is fitted on what calibration saw: a new object's terms are held to that range,
        # so a probe misfit ten times any seen cannot scale the margin tenfold unverified.
        return np.clip(terms, *self.term_range)

    def sigma(self, d: Difficulty, exclude_self: bool = False) -> np.ndarray:
        """σ(x) of each object of ``d`` (1 for the split margin)."""
        if self.method == "split":
            return np.ones(len(d))
        return np.maximum(self._terms(d, exclude_self) @ self.weights, self.sigma_floor)

    def quantile(self, level: float) -> float:
        return upper_quantile(self.normalized, level)

    def crush_quantile(self, level: float) -> float:
        if self.crush_scores is None:
            return math.inf
        return lower_quantile(self.crush_normalized, level)

    def bound(self, d: Difficulty, level: float, crush_level: float | None = None) -> Bound:
        """The calibrated factors at ``level`` (and the crush side at ``crush_level``,
        default the same) for the objects of ``d``."""
        sigma = self.sigma(d)
        factor = np.exp(self.location + self.quantile(level) * sigma)
        qc = self.crush_quantile(level if crush_level is None else crush_level)
        return Bound(factor, np.exp(self.crush_location + qc * sigma))

    def describe(self) -> dict[str, Any]:
        """Plain values for results.json."""
        return {"method": self.method, "n": len(self.scores),
                "certified_up_to": len(self.scores) / (len(self.scores) + 1),
                "location": self.location,
                "sigma_weights": dict(zip(DIFFICULTY_TERMS, map(float, self.weights),
                                          strict=True)),
                "crush_side": self.crush_scores is not None,
                "crush_labels": (int(np.isfinite(self.crush_scores).sum())
                                 if self.crush_scores is not None else 0)}


def score_folds(n: int, folds: int, seed: int, groups: Sequence[str] | None = None
                ) -> list[np.ndarray]:
    """Held-out index sets: one per group where there are two or more, else seeded folds."""
    if groups is not None and len(set(groups)) > 1:
        g = np.asarray(groups)
        return [np.flatnonzero(g == name) for name in sorted(set(g.tolist()))]
    order = np.random.default_rng(seed).permutation(n)
    k = min(folds, n)
    return [order[f::k] for f in range(k)]


def cross_validate(method: str, scores: np.ndarray, difficulty: Difficulty, alpha: float,
                   folds: int, seed: int, neighbours: int,
                   groups: Sequence[str] | None = None) -> dict[str, float]:
    """Success share and median excess of ``method`` calibrated on the other folds' scores
    (the other groups', where ``groups`` has two or more) and applied to each held-out one
    (success: the bound is at or above the score)."""
    n = len(scores)
    covered, excess = [], []
    for test in score_folds(n, folds, seed, groups):
        train = np.setdiff1d(np.arange(n), test)
        if len(train) < 2:
            continue
        cm = ConformalMargin.fit(method, scores[train], difficulty.subset(train),
                                 neighbours=neighbours)
        log_bound = np.log(cm.bound(difficulty.subset(test), 1.0 - alpha).factor)
        ok = log_bound >= scores[test]
        covered += ok.tolist()
        excess += np.expm1(log_bound[ok] - scores[test][ok]).tolist()
    return {"cv_success": float(np.mean(covered)) if covered else math.nan,
            "cv_median_excess": float(np.median(excess)) if excess else math.nan}


def choose_method(settings: CalibrationSettings, scores: np.ndarray, difficulty: Difficulty,
                  groups: Sequence[str] | None = None
                  ) -> tuple[str, dict[str, dict[str, float]]]:
    """``settings.method``, or for "auto" the method with the smaller cross-validated excess
    among those within a point of 1 - α (else the one that covers most); with both CV
    figures. ``groups`` (the training shapes, with ``cross_validation: shape``) are held out
    whole, so that the choice is made under the shift the test stream brings."""
    cv = {m: cross_validate(m, scores, difficulty, settings.alpha, settings.folds,
                            settings.seed, settings.neighbours, groups)
          for m in ("split", "local")}
    if settings.method != "auto":
        return settings.method, cv
    ok = [m for m in cv if cv[m]["cv_success"] >= 1.0 - settings.alpha - 0.01]
    if ok:
        return min(ok, key=lambda m: (cv[m]["cv_median_excess"], m != "split")), cv
    return max(cv, key=lambda m: cv[m]["cv_success"]), cv
