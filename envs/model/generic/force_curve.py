"""An object's force–deflection points between flat palms, read as one line or two slopes.

The paper's probe fits one line f = D·x + f_0 (its Fig. 5, :func:`fit_line`), which
describes a linear object; :func:`curvature` says how far the points bend from it. A foam
or fruit that stiffens as it is squeezed (``spring_laws``) is not linear: its slope at
small compression is not its slope at the grasp's compression. :func:`fit_force_curve`
reads the curve as the continuous two-slope (hinge) line that fits the points best:

    f = f_0 + D_s x + (D_l - D_s) max(x - x_k, 0)

with D_s the small-strain slope, D_l the large-strain slope and x_k the knee. For each
split of the points (at least ``min_side`` on either side) the hinge is a linear least
squares problem, exact, with a knee at a point or between the split's two points; the
split with the smallest residual wins. A linear object reads
D_l ≈ D_s and a knee that means nothing; ``stiffening`` = D_l / D_s says which.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

LARGE_STRAIN_FLOOR = 0.01
"""The least D_l / D_s an observation reads (:func:`curve_observation`)."""


@dataclass(frozen=True)
class ForceCurve:
    """The two-slope fit of a probe's points, and the points."""

    small_strain_n_per_m: float
    """D_s: the slope below the knee, N/m."""
    large_strain_n_per_m: float
    """D_l: the slope above the knee, N/m."""
    knee_m: float
    """x_k: the compression at the knee, m."""
    r_squared: float
    forces_n: np.ndarray
    displacements_m: np.ndarray
    """The points fitted: known squeeze force, N, and the compression it produced, m."""

    @property
    def stiffening(self) -> float:
        """D_l / D_s: 1 for a linear object, above 1 where it stiffens."""
        return self.large_strain_n_per_m / self.small_strain_n_per_m

    def to_dict(self) -> dict[str, object]:
        """JSON-ready fields (``info["probe"]``)."""
        return {"curve_small_strain_n_per_m": self.small_strain_n_per_m,
                "curve_large_strain_n_per_m": self.large_strain_n_per_m,
                "curve_knee_m": self.knee_m, "curve_r_squared": self.r_squared,
                "curve_forces_n": self.forces_n.tolist(),
                "curve_displacements_m": self.displacements_m.tolist()}


def fit_line(x: np.ndarray, f: np.ndarray) -> tuple[float, float, float]:
    """Least-squares line f = D·x + f_0: slope D, intercept f_0 (the reference's error, a
    lifted object's hang) and R². With fewer than two distinct x, D is infinite."""
    x, f = np.asarray(x, dtype=float), np.asarray(f, dtype=float)
    xc = x - x.mean()
    denom = float(np.dot(xc, xc))
    if denom <= 0.0:
        return math.inf, float(f.mean()), 0.0
    slope = float(np.dot(xc, f - f.mean())) / denom
    intercept = float(f.mean() - slope * x.mean())
    return slope, intercept, _r_squared(f, slope * x + intercept)


def _r_squared(f: np.ndarray, predicted: np.ndarray) -> float:
    """1 - SS_res / SS_tot about the mean of ``f`` (1 when ``f`` is constant)."""
    ss_res = float(np.sum((f - predicted) ** 2))
    ss_tot = float(np.sum((f - f.mean()) ** 2))
    return (1.0 - ss_res / ss_tot) if ss_tot > 0 else 1.0


def curvature(x: np.ndarray, f: np.ndarray) -> float:
    """|s2 - s1| / mean(|s1|, |s2|), s1 and s2 the slopes of the first and second half of
    the points (sharing the middle one when their number is odd); 0 below three points."""
    n = len(x)
    if n < 3:
        return 0.0
    h = (n + 1) // 2
    s1, s2 = fit_line(x[:h], f[:h])[0], fit_line(x[n // 2 :], f[n // 2 :])[0]
    if not (math.isfinite(s1) and math.isfinite(s2)) or abs(s1) + abs(s2) == 0:
        return math.inf
    return abs(s2 - s1) / (0.5 * (abs(s1) + abs(s2)))


def hinge_line(x: np.ndarray, f0: float, small: float, large: float, knee: float
               ) -> np.ndarray:
    """The two-slope line at compressions ``x``, N."""
    x = np.asarray(x, dtype=float)
    return f0 + small * x + (large - small) * np.maximum(x - knee, 0.0)


def fit_force_curve(x: np.ndarray, f: np.ndarray, min_side: int = 2) -> ForceCurve:
    """The least-squares two-slope line through (x, f) (module docstring). Needs at least
    2 ``min_side`` points with distinct compressions on either side of some knee."""
    x, f = np.asarray(x, dtype=float), np.asarray(f, dtype=float)
    order = np.argsort(x, kind="stable")
    xs, fs = x[order], f[order]
    n = len(xs)
    if n < 2 * min_side or xs[min_side - 1] >= xs[n - min_side]:
        raise ValueError(f"a two-slope fit needs {2 * min_side} points or more with distinct"
                         f" compressions on either side of a knee; got {n}")
    best: tuple[float, np.ndarray, float] | None = None

    def consider(basis: np.ndarray, knee: float | None, lo: float = 0.0, hi: float = 0.0
                 ) -> None:
        nonlocal best
        coef, *_ = np.linalg.lstsq(basis, fs, rcond=None)
        sse = float(np.sum((basis @ coef - fs) ** 2))
        if knee is None:  # f0 + s x + [x > x_i] (b x - c): the knee is c / b, in [lo, hi]
            if coef[2] == 0.0 or not lo <= coef[3] / coef[2] <= hi:
                return
            knee, coef = float(coef[3] / coef[2]), coef[:3]
        if best is None or sse < best[0]:
            best = (sse, coef, float(knee))

    ones = np.ones(n)
    for i in range(min_side - 1, n - min_side + 1):  # knees at the points
        consider(np.column_stack([ones, xs, np.maximum(xs - xs[i], 0.0)]), xs[i])
    for i in range(min_side - 1, n - min_side):  # knees between points i and i + 1
        right = (np.arange(n) > i).astype(float)
        consider(np.column_stack([ones, xs, right * xs, -right]), None, xs[i], xs[i + 1])
    assert best is not None  # the check above leaves a knee between distinct points
    _, (f0, small, bend), knee = best
    large = float(small + bend)
    return ForceCurve(float(small), large, knee,
                      _r_squared(fs, hinge_line(xs, f0, small, large, knee)), f, x)


def curve_observation(curve: ForceCurve | None) -> tuple[float, float]:
    """(D_s, D_l) for an observation; (0, 0) where no curve was measured or it is not
    finite (a failed probe). D_l reads at least ``LARGE_STRAIN_FLOOR`` D_s: a slope that
    falls to zero or below it (an object yielding under the probe) would otherwise leave
    the observation space, and the log that tables and regressors take of it."""
    if curve is None:
        return 0.0, 0.0
    small, large = curve.small_strain_n_per_m, curve.large_strain_n_per_m
    if not (math.isfinite(small) and math.isfinite(large) and small > 0.0):
        return 0.0, 0.0
    return small, max(large, LARGE_STRAIN_FLOOR * small)
