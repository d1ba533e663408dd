"""The recursion of the paper's title as online coverage: each grasp's outcome moves the
confidence of the next.

Unseen shapes are not exchangeable with the training ones, so a margin calibrated on
training labels need not hold on the test stream. Adaptive conformal inference (Gibbs &
Candès 2021) corrects it from the outcomes alone: with err_t = 1 after a failed lift,

    α_{t+1} = α_t + γ (α - err_t),

and the next force uses the calibrated quantile at level 1 - α_t. A failure widens the
margin by γ(1 - α), a success narrows it by γα, and over any stream of T grasps the failure
share stays within (max(α, 1 - α) + γ) / (γ T) of α, whatever the shift. A crush moves the
crush side's own α the same way: the force then stays further below the crush bound.

The step γ is chosen on training objects only (:func:`choose_rate`): a stream in which each
training shape in turn is held out, calibrated on the others, so that the stream shifts as
the test stream does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from softgrasp.agents.calibration import (
    Bound,
    CalibrationSettings,
    ConformalMargin,
    Difficulty,
)

LIFT_FAILURES = ("slipped", "dropped")
"""Outcomes that say the force was too small (a crush says it was too large)."""


@dataclass
class AdaptiveCoverage:
    """One learner's calibrated margin and its two running miscoverage levels."""

    margin: ConformalMargin
    alpha: float
    rate: float
    alpha_t: float = math.nan
    crush_alpha_t: float = math.nan
    failures: int = 0
    crushes: int = 0
    steps: int = 0

    def __post_init__(self) -> None:
        if math.isnan(self.alpha_t):
            self.alpha_t = self.alpha
        if math.isnan(self.crush_alpha_t):
            self.crush_alpha_t = self.alpha

    def bound(self, d: Difficulty) -> Bound:
        """The factors for the next object(s) at the current levels (past what the
        calibration can certify, the largest calibration score's:
        :func:`~softgrasp.agents.calibration.upper_quantile`)."""
        return self.margin.bound(d, _level(self.alpha_t), _level(self.crush_alpha_t))

    def update(self, outcome: str) -> None:
        """Move both levels by one grasp's outcome ("diverged" says nothing: ignored)."""
        if outcome == "diverged":
            return
        lift_err = float(outcome in LIFT_FAILURES)
        crush_err = float(outcome == "crushed")
        self.alpha_t += self.rate * (self.alpha - lift_err)
        self.crush_alpha_t += self.rate * (self.alpha - crush_err)
        self.failures += int(lift_err)
        self.crushes += int(crush_err)
        self.steps += 1


def _level(alpha_t: float) -> float:
    return float(min(max(1.0 - alpha_t, 0.0), 1.0))


def simulate_stream(margin: ConformalMargin, scores: np.ndarray, difficulty: Difficulty,
                    alpha: float, rate: float, state: AdaptiveCoverage | None = None
                    ) -> tuple[np.ndarray, np.ndarray, AdaptiveCoverage]:
    """Adaptive coverage over known scores in order: success is the bound at or above the
    score. Returns success and excess (bound over truth - 1) per step, and the state."""
    aci = state or AdaptiveCoverage(margin, alpha, rate)
    aci.margin = margin
    ok, excess = [], []
    for i in range(len(scores)):
        log_b = float(np.log(aci.bound(difficulty.subset(np.array([i]))).factor[0]))
        hit = log_b >= scores[i]
        ok.append(hit)
        excess.append(math.expm1(log_b - scores[i]))
        aci.update("success" if hit else "slipped")
    return np.array(ok, dtype=bool), np.array(excess), aci


def choose_rate(settings: CalibrationSettings, method: str, scores: np.ndarray,
                difficulty: Difficulty, groups: Sequence[str]) -> tuple[float, dict]:
    """γ from ``settings.rates``: each group (training shape) is streamed, in a seeded
    order, with the margin calibrated on the other groups, one group after another; the
    smallest median excess among the rates whose stream success is within a point of
    1 - α, else the rate with the highest success. With one group, seeded folds stand in."""
    groups = np.asarray(groups)
    names = sorted(set(groups.tolist()))
    rng = np.random.default_rng(settings.seed)
    if len(names) < 2:
        fold = rng.permutation(len(scores)) % settings.folds
        groups, names = fold.astype(str), sorted({str(f) for f in fold})
    found = {}
    for rate in settings.rates:
        state, ok, exc = None, [], []
        order_rng = np.random.default_rng(settings.seed)
        for g in names:
            test = np.flatnonzero(groups == g)
            train = np.flatnonzero(groups != g)
            if len(train) < 2 or len(test) == 0:
                continue
            test = order_rng.permutation(test)
            cm = ConformalMargin.fit(method, scores[train], difficulty.subset(train),
                                     neighbours=settings.neighbours)
            hit, excess, state = simulate_stream(cm, scores[test], difficulty.subset(test),
                                                 settings.alpha, rate, state)
            ok += hit.tolist()
            exc += excess[hit].tolist()
        found[rate] = {"stream_success": float(np.mean(ok)) if ok else math.nan,
                       "stream_median_excess": float(np.median(exc)) if exc else math.nan}
    good = [r for r, v in found.items() if v["stream_success"] >= 1 - settings.alpha - 0.01]
    if good:
        best = min(good, key=lambda r: (found[r]["stream_median_excess"], r))
    else:
        best = max(found, key=lambda r: (found[r]["stream_success"], -r))
    return float(best), {str(r): v for r, v in found.items()}
