"""The calibration layer against coverage known exactly, and the online recursion on a
shifted stream."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softgrasp.agents.calibration import (
    CalibrationSettings,
    ConformalMargin,
    Difficulty,
    choose_method,
    lower_quantile,
    upper_quantile,
)
from softgrasp.agents.online_coverage import AdaptiveCoverage, choose_rate, simulate_stream


def _objects(rng: np.random.Generator, n: int, scale: float = 1.0
             ) -> tuple[np.ndarray, Difficulty]:
    """Scores log(F*/F̂) whose spread is 0.05 on one half of key space and 0.25 on the other:
    a predictor whose error is known exactly, and harder in one region."""
    keys = rng.normal(size=(n, 3))
    sigma = np.where(keys[:, 0] > 0, 0.25, 0.05) * scale
    return rng.normal(0.0, sigma), Difficulty(keys, np.zeros(n), np.zeros(n))


def test_quantiles_are_the_finite_sample_order_statistics() -> None:
    a = np.arange(1.0, 20.0)  # n = 19: level 0.9 -> the ceil(20 * 0.9) = 18th
    assert upper_quantile(a, 0.9) == 18.0
    assert upper_quantile(a, 0.99) == 19.0  # beyond n: the largest (not certified)
    assert lower_quantile(a, 0.9) == 2.0    # floor(20 * 0.1) = 2nd
    assert lower_quantile(a[:5], 0.9) == -math.inf  # 5 scores cannot certify 10%


@pytest.mark.parametrize("method", ["split", "local"])
@pytest.mark.parametrize("level", [0.8, 0.9, 0.95])
def test_exchangeable_coverage_is_the_nominal_level(method: str, level: float) -> None:
    """Split conformal covers at least ``level`` and at most ``level + 1/(n+1)`` on average
    over exchangeable draws; 300 repetitions put the mean within 1.5 points of it."""
    rng = np.random.default_rng(7)
    n = 99
    covered = []
    for _ in range(300):
        s, d = _objects(rng, n)
        t, dt = _objects(rng, 50)
        bound = ConformalMargin.fit(method, s, d).bound(dt, level)
        covered.append(np.mean(np.log(bound.factor) >= t))
    assert level - 0.015 <= np.mean(covered) <= level + 1 / (n + 1) + 0.015


def test_local_margin_is_tighter_where_labels_agree() -> None:
    rng = np.random.default_rng(3)
    s, d = _objects(rng, 300)
    t, dt = _objects(rng, 2000)
    local = ConformalMargin.fit("local", s, d)
    split = ConformalMargin.fit("split", s, d)
    lb, sb = (np.log(m.bound(dt, 0.9).factor) for m in (local, split))
    easy = dt.keys[:, 0] <= 0
    assert np.median(lb[easy]) < 0.6 * np.median(sb[easy])  # narrower where easy
    assert np.mean(lb[~easy] >= t[~easy]) > np.mean(sb[~easy] >= t[~easy])  # covers hard ones
    settings = CalibrationSettings(alpha=0.1)
    method, cv = choose_method(settings, s, d)
    assert method == "local" and cv["local"]["cv_median_excess"] < cv["split"]["cv_median_excess"]


def test_crush_side_and_a_window_too_narrow() -> None:
    rng = np.random.default_rng(5)
    s, d = _objects(rng, 200)
    wide = ConformalMargin.fit("split", s, d, crush_scores=s + 2.0)
    narrow = ConformalMargin.fit("split", s, d, crush_scores=s + 0.05)
    t, dt = _objects(rng, 100)
    assert not wide.bound(dt, 0.9).window_too_narrow.any()
    assert narrow.bound(dt, 0.9).window_too_narrow.all()
    none = ConformalMargin.fit("split", s, d, crush_scores=np.full(200, math.inf))
    assert np.isinf(none.bound(dt, 0.9).crush_factor).all()  # no crush found: no bound


def test_online_coverage_recovers_under_shift() -> None:
    """Calibrated on one distribution, streamed on one twice as wide: the static margin
    falls short of 1 - α, the adaptive one recovers to within 3 points."""
    rng = np.random.default_rng(11)
    s, d = _objects(rng, 200)
    t, dt = _objects(rng, 2000, scale=2.0)
    margin = ConformalMargin.fit("local", s, d)
    static, _, _ = simulate_stream(margin, t, dt, alpha=0.05, rate=0.0)
    adaptive, _, state = simulate_stream(margin, t, dt, alpha=0.05, rate=0.02)
    assert static.mean() < 0.92
    assert abs(adaptive.mean() - 0.95) <= 0.03
    assert state.steps == 2000 and state.failures == int((~adaptive).sum())


def test_each_outcome_moves_its_own_side() -> None:
    rng = np.random.default_rng(2)
    s, d = _objects(rng, 50)
    aci = AdaptiveCoverage(ConformalMargin.fit("split", s, d), alpha=0.05, rate=0.1)
    aci.update("slipped")
    assert aci.alpha_t == pytest.approx(0.05 - 0.1 * 0.95)
    assert aci.crush_alpha_t == pytest.approx(0.05 + 0.1 * 0.05)
    aci.update("crushed")
    assert aci.crush_alpha_t == pytest.approx(0.055 - 0.095)
    aci.update("diverged")
    assert aci.steps == 2


def test_rate_is_chosen_on_a_shape_shifted_stream() -> None:
    """Two 'shapes' whose errors differ twofold: streaming one with the other's margin needs
    γ > 0 to come within a point of 1 - α, so a positive rate is chosen."""
    rng = np.random.default_rng(4)
    s1, d1 = _objects(rng, 150, scale=0.7)
    s2, d2 = _objects(rng, 150, scale=1.4)
    s = np.concatenate([s1, s2])
    d = Difficulty(np.vstack([d1.keys, d2.keys]), np.zeros(300), np.zeros(300))
    settings = CalibrationSettings(rates=(0.0, 0.005, 0.01, 0.02, 0.05))
    rate, streams = choose_rate(settings, "split", s, d, ["a"] * 150 + ["b"] * 150)
    assert rate > 0 and streams[str(rate)]["stream_success"] >= 0.94
    assert streams["0.0"]["stream_success"] < 0.93


@pytest.mark.parametrize(("field", "value", "allowed"), [
    ("alpha", 0.7, "(0, 0.5]"), ("method", "mondrian", "'split', 'local', 'auto'"),
    ("folds", 1, "[2, 100]"), ("levels", (0.4,), "[0.5, 1)"),
    ("cross_validation", "loo", "'random', 'shape'"), ("holdout_objects", -1, "[0, 100000]")])
def test_bad_settings_name_the_field_and_range(field: str, value: object, allowed: str) -> None:
    with pytest.raises(ValueError, match=f"CalibrationSettings.{field}") as err:
        CalibrationSettings(**{field: value})
    assert allowed in str(err.value)
