"""The evaluation report's figures (matplotlib), each with the caption report.md prints.

Every ``*_figure`` function returns the figure, unsaved, so that a test can inspect its
axes; :func:`softgrasp.experiments.reporting.report.save_figure` writes it. The captions are
here, next to what they describe, so that a changed plot and its caption change together.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from softgrasp.envs.labels.oracle_labels import OracleLabel
from softgrasp.envs.model.generic.force_curve import hinge_line
from softgrasp.envs.rig.trial import GraspOutcome
from softgrasp.experiments.scoring import METHODS

FIG5_OBJECTS = 4
"""Probes drawn in the paper's Fig. 5 panel (at quantiles of the measured D)."""
TYPICAL_D_ERROR = 0.10
"""A probe whose |D/D_true - 1| exceeds this is not typical (not drawn in Fig. 5)."""
MIN_R_SQUARED = 0.99
"""A probe whose line fit f = D·x + f0 explains less than this of the force is not typical."""
EXCESS_LINEAR_PCT = 1.0
"""The excess axis is symmetric-log: linear within ±1%, logarithmic beyond."""
_FIT_FLAGS = ("deformability_fit_ok", "fit_ok")
_MARKERS = {"table_nearest": "o", "table_interpolated": "s", "table_recursive": "D",
            "sb3": "^", "coulomb_baseline": "v", "weight_ratio": "P", "fos_baseline": "X",
            "max_force": "_"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# -- which probes are typical ------------------------------------------------------------------
@dataclass(frozen=True)
class ProbeCheck:
    """One scored object's probe, judged typical (drawn in Fig. 5) or not (listed)."""

    index: int
    object: str
    shape: str
    measured_d: float
    true_d: float
    r_squared: float
    why: str | None
    """None for a typical probe; else why it is not (fit refused, poor R², |D error|)."""

    @property
    def d_error(self) -> float:
        return self.measured_d / self.true_d - 1.0 if self.true_d > 0 else math.nan


def check_probes(labels: Sequence[OracleLabel], d_true: Sequence[float]) -> list[ProbeCheck]:
    """Judge each label's probe: its fit flag (when the probe reports one), its R² and its
    |D error| against the lattice's exact stiffness (when known)."""
    out = []
    for i, (lab, truth) in enumerate(zip(labels, d_true, strict=True)):
        probe = lab.probe or {}
        d = float(lab.observation[1])
        r2 = float(probe.get("deformability_r_squared", math.nan))
        reasons = []
        if not probe.get("displacements_m"):
            reasons.append("no probe points recorded")
        flag = next((k for k in _FIT_FLAGS if k in probe), None)
        if flag is not None and not probe[flag]:
            why = probe.get("deformability_reason") or probe.get("reason")
            reasons.append("fit refused" + (f" ({why})" if why else ""))
        if math.isfinite(r2) and r2 < MIN_R_SQUARED:
            reasons.append(f"R² {r2:.3f} < {MIN_R_SQUARED}")
        check = ProbeCheck(i, lab.spec.content_hash(), lab.spec.shape, d, float(truth), r2,
                           None)
        err = check.d_error
        if not math.isfinite(err):
            reasons.append("true D unknown")
        elif abs(err) > TYPICAL_D_ERROR:
            reasons.append(f"|D error| {100 * abs(err):.0f}% > {100 * TYPICAL_D_ERROR:.0f}%")
        out.append(replace(check, why="; ".join(reasons) or None))
    return out


def fig5_picks(checks: Sequence[ProbeCheck], n: int = FIG5_OBJECTS) -> list[ProbeCheck]:
    """``n`` typical probes at evenly spaced quantiles of the measured D, soft to stiff."""
    typical = sorted((c for c in checks if c.why is None), key=lambda c: c.measured_d)
    if not typical:
        return []
    at = np.unique(np.round(np.linspace(0, len(typical) - 1, min(n, len(typical)))))
    return [typical[int(k)] for k in at]


# -- Fig. 1: deformability ------------------------------------------------------------------
def deformability_figure(labels: Sequence[OracleLabel], checks: Sequence[ProbeCheck]):
    """Left: the typical probes, one small panel each (its own compression scale: a soft
    object compresses a hundred times more than a stiff one). Right: every D error."""
    plt = _plt()
    fig = plt.figure(figsize=(12, 5.2))
    grid = fig.add_gridspec(2, 4, width_ratios=(1, 1, 0.15, 2.1))
    picks = fig5_picks(checks)
    for k in range(FIG5_OBJECTS):
        ax = fig.add_subplot(grid[k // 2, k % 2])
        if k >= len(picks):
            ax.text(0.5, 0.5, "no typical probe" if not picks else "", ha="center",
                    va="center", transform=ax.transAxes)
            ax.set_axis_off()
            continue
        c = picks[k]
        probe = labels[c.index].probe
        x = 1e3 * np.asarray(probe["displacements_m"])
        f = np.asarray(probe["forces_n"])
        top = _draw_curve(ax, probe, f"C{k}") if "curve_forces_n" in probe else (x.max(),
                                                                                 f.max())
        ax.plot(x, f, "o", color=f"C{k}", label="probe points")
        xs = np.linspace(0, 1.1 * top[0], 20)
        ax.plot(xs, f.mean() + c.measured_d * (xs - x.mean()) / 1e3, "-", color=f"C{k}",
                lw=1, label="fit")
        if "curve_forces_n" in probe:
            ax.legend(fontsize=6, loc="upper left")
        ax.set_xlim(0, 1.1 * top[0])
        ax.set_ylim(0, 1.15 * top[1])
        ax.set_title(f"{c.shape}: D = {c.measured_d:.0f} N/m\n(true {c.true_d:.0f},"
                     f" error {100 * c.d_error:+.1f}%)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("compression x (mm)", fontsize=8)
        ax.set_ylabel("force above touch f (N)", fontsize=8)

    ax_err = fig.add_subplot(grid[:, 3])
    ok = [c for c in checks if math.isfinite(c.d_error)]
    for typical, style, name in ((True, {"marker": "o", "color": "C0"}, "typical"),
                                 (False, {"marker": "x", "color": "C3"}, "atypical (listed)")):
        pts = [c for c in ok if (c.why is None) == typical]
        if pts:
            ax_err.plot([c.true_d for c in pts], [100 * c.d_error for c in pts], ls="none",
                        ms=5, label=f"{name}: {len(pts)}", **style)
        if not typical:
            mid = math.sqrt(min(c.true_d for c in ok) * max(c.true_d for c in ok))
            for c in pts:
                right = c.true_d > mid  # label towards the middle, never off the axes
                ax_err.annotate(f"{c.shape} {c.object[:6]}", (c.true_d, 100 * c.d_error),
                                xytext=(-5 if right else 5, 5), textcoords="offset points",
                                ha="right" if right else "left", fontsize=6.5, color="C3")
    ax_err.axhspan(-100 * TYPICAL_D_ERROR, 100 * TYPICAL_D_ERROR, color="0.9", zorder=0,
                   label=f"±{100 * TYPICAL_D_ERROR:.0f}%")
    ax_err.axhline(0, color="k", lw=0.8)
    ax_err.set(xscale="log", xlabel="true D, the lattice's exact stiffness (N/m)",
               ylabel="D error, D/D_true − 1 (%)", title="probe error, every scored object")
    if ok and max(abs(100 * c.d_error) for c in ok) > 50:
        set_excess_scale(ax_err, "y", linthresh=10.0)
        ax_err.set_ylim(*(_decade_bound(f([100 * c.d_error for c in ok] + [s * 10.0]))
                          for f, s in ((min, -1), (max, 1))))
    readable_log_ticks(ax_err, [c.true_d for c in ok])
    if ok:
        ax_err.legend(fontsize=7, loc="best")
    fig.suptitle("the paper's Fig. 5 from typical probes: f = D·x + f0", x=0.24, fontsize=10)
    return fig


def _draw_curve(ax, probe: dict[str, Any], color: str) -> tuple[float, float]:
    """A probe's curve stage (``ProbeSettings.curve_strain``): its points and two-slope
    line, dashed, and the slopes in the legend; the largest compression (mm) and force."""
    x = 1e3 * np.asarray(probe["curve_displacements_m"])
    f = np.asarray(probe["curve_forces_n"])
    small, large = probe["curve_small_strain_n_per_m"], probe["curve_large_strain_n_per_m"]
    knee = 1e3 * probe["curve_knee_m"]
    ax.plot(x, f, ".", color=color, alpha=0.6, label="curve points")
    xs = np.linspace(0.0, 1.05 * x.max(), 60)
    f0 = float(np.mean(f - hinge_line(x, 0.0, small, large, knee) / 1e3))
    ax.plot(xs, f0 + hinge_line(xs, 0.0, small, large, knee) / 1e3, "--", color="k", lw=0.8,
            label=f"two slopes {small:.0f} / {large:.0f} N/m")
    return float(x.max()), float(f.max())


DEFORMABILITY_CAPTION = (
    "Left: the probe of {n} typical scored objects (picked at evenly spaced quantiles of"
    " the measured D among probes whose line fit is sound (R² ≥ {r2}, not refused) and"
    " whose |D error| is at most {typ:.0f}%): each point is a known squeeze force held"
    " after light touch against the compression it produced; the line is the least-squares"
    " fit whose slope is the measured D. Steeper is stiffer. Right: every scored object's"
    " D error against its true D (log axis); the grey band is ±{typ:.0f}%; crosses are the"
    " atypical probes listed below the figure. Where the probe pressed on (a curve stage),"
    " its further points are small dots and the dashed line is its two-slope fit.")


def _decade_bound(v: float) -> float:
    """A symlog limit just past ``v``'s decade, so that the decade's tick is drawn."""
    return math.copysign(1.25 * 10.0 ** math.ceil(math.log10(abs(v))), v) if v else 0.0


def readable_log_ticks(ax, values: Sequence[float], axis: str = "x", most: int = 6) -> None:
    """Plain-number ticks at 1-2-5 steps inside the data's range, at most ``most`` of them,
    no minor labels: a log axis spanning less than a decade otherwise labels its minor
    ticks, and they overlap."""
    import matplotlib.ticker as mticker

    v = [x for x in values if math.isfinite(x) and x > 0]
    if not v:
        return
    lo, hi = min(v), max(v)
    ticks: list[float] = []
    for steps in ((1,), (1, 3), (1, 2, 5), (1, 2, 3, 5, 7)):
        cand = [m * 10.0 ** e for e in range(math.floor(math.log10(lo)) - 1,
                                            math.ceil(math.log10(hi)) + 1) for m in steps]
        cand = [t for t in cand if lo / 1.3 <= t <= hi * 1.3]
        if len(cand) > most:
            break
        ticks = cand
        if len(ticks) >= 3:
            break
    axis_obj = ax.xaxis if axis == "x" else ax.yaxis
    if ticks:
        axis_obj.set_major_locator(mticker.FixedLocator(ticks))
    axis_obj.set_major_formatter(mticker.FuncFormatter(lambda t, _pos: f"{t:g}"))
    axis_obj.set_minor_formatter(mticker.NullFormatter())


# -- Fig. 2: commands against F* ------------------------------------------------------------
def commands_figure(commands: dict[str, list[float]], oracle: Sequence[float],
                    outcomes: dict[str, list[GraspOutcome]]):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8.5, 5.2))
    names = [m for m in METHODS if m in commands]
    for k, m in enumerate(names):
        won = [o.success for o in outcomes.get(m, [])] or [True] * len(commands[m])
        f, c = np.asarray(oracle), np.asarray(commands[m])
        col = f"C{k}"
        w = np.asarray(won, dtype=bool)
        ax.plot(f[w], c[w], _MARKERS.get(m, "o"), ms=5, color=col, label=m)
        ax.plot(f[~w], c[~w], _MARKERS.get(m, "o"), ms=5, mfc="none", color=col)
    values = [v for m in names for v in commands[m] if v > 0]
    lim = [min([*oracle, *values]) * 0.8, max([*oracle, *values]) * 1.25]
    ax.plot(lim, lim, "k-", lw=0.9, label="F = F*")
    ax.plot(lim, [1.1 * v for v in lim], "k:", lw=0.8, label="F = 1.1 F* (10% excess)")
    ax.set(xscale="log", yscale="log", xlim=lim, ylim=lim,
           xlabel="oracle F*, the smallest squeeze force that lifted it (N)",
           ylabel="commanded squeeze force F (N)",
           title="each method's command against the oracle, per scored object")
    readable_log_ticks(ax, [*oracle, *values], "x")
    readable_log_ticks(ax, [*oracle, *values], "y")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5),
              title="filled: success\nhollow: failure", title_fontsize=7)
    return fig


COMMANDS_CAPTION = (
    "Each marker is one scored test object: its oracle F* (x) against the squeeze force a"
    " method commanded for it (y), both on log axes. On the solid line F = F* the command is"
    " exactly the minimum; above it the grasp squeezes harder than needed (the vertical"
    " distance is the excess, the dotted line marks 10%), below it the grasp is expected to"
    " slip or drop. Filled markers succeeded in the real trial, hollow ones failed."
    " max_force is the flat row at the action space's cap; table_recursive shows round 0's"
    " (prequential) commands.")


# -- Fig. 3: success and excess per method -----------------------------------------------------
def set_excess_scale(ax, axis: str = "x", linthresh: float = EXCESS_LINEAR_PCT) -> None:
    """A percentage axis on a symmetric log scale, linear within ±``linthresh``: the excess
    axis, so that a method's 5% and another's 1500% can both be read."""
    import matplotlib.ticker as mticker

    axis_obj = ax.xaxis if axis == "x" else ax.yaxis
    (ax.set_xscale if axis == "x" else ax.set_yscale)("symlog", linthresh=linthresh,
                                                      linscale=0.5)
    axis_obj.set_major_locator(mticker.SymmetricalLogLocator(base=10, linthresh=linthresh))
    axis_obj.set_major_formatter(mticker.FuncFormatter(lambda t, _pos: f"{t:g}%"))


def methods_figure(results: dict[str, Any]):
    plt = _plt()
    methods = results["methods"]
    names = [m for m in METHODS if m in methods][::-1]  # first method on top
    y = np.arange(len(names))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 0.45 * len(names) + 2.2), sharey=True)
    rate = np.array([100 * methods[m]["success_rate"] for m in names])
    lo = np.array([100 * methods[m]["success_ci95"][0] for m in names])
    hi = np.array([100 * methods[m]["success_ci95"][1] for m in names])
    a1.barh(y, rate, xerr=np.vstack([rate - lo, hi - rate]), capsize=3, color="C0")
    for yi, r, h in zip(y, rate, hi, strict=True):
        inside = r >= 15  # a short bar's value goes past its whisker
        a1.text(2 if inside else h + 2, yi, f"{r:.0f}%", va="center", fontsize=7,
                color="w" if inside else "k")
    a1.set_yticks(y, names)
    a1.set(xlim=(0, 105), xlabel="success rate (%), bars: Wilson 95% interval",
           title=f"success over {_n(results)} scored objects")
    med = [methods[m]["median_excess_force"] for m in names]
    p90 = [methods[m]["p90_excess_force"] for m in names]
    for vals, dy, label, col in ((med, 0.2, "median", "C1"), (p90, -0.2, "90th percentile",
                                                              "C2")):
        pct = [100 * v if v is not None else 0.0 for v in vals]
        a2.barh(y + dy, pct, 0.38, label=label, color=col)
        for yi, v, p in zip(y, vals, pct, strict=True):
            text = "no successes" if v is None else f"{p:.1f}%"
            a2.text(max(p, 0) * 1.15 + 0.1, yi + dy, text, va="center", fontsize=6.5)
    set_excess_scale(a2, "x")
    top = max([100 * v for v in med + p90 if v is not None] + [10.0])
    a2.set_xlim(min([100 * v for v in med + p90 if v is not None] + [0.0]) * 1.5, top * 8)
    a2.axvline(0, color="k", lw=0.8)
    a2.set(xlabel="excess force F/F* − 1 over successes (%, symmetric log)",
           title="how much more than F* the successes squeezed")
    a2.legend(fontsize=7, loc="upper right")
    return fig


METHODS_CAPTION = (
    "Left: each method's share of scored test objects lifted and held (bar), with its"
    " Wilson 95% interval (whisker). Right: the excess force F/F* − 1 of its successful"
    " grasps, median and 90th percentile, on a symmetric-log axis (linear within ±1%,"
    " logarithmic beyond) so that a few percent and a thousand percent are both readable;"
    " shorter is more economical, but only next to a high success rate. A negative excess"
    " means a grasp held just below the oracle's F* (F* is found to a tolerance).")


def _n(results: dict[str, Any]) -> int:
    return int(results.get("counts", {}).get("scored", 0))


# -- Fig. 4: recursive refinement ----------------------------------------------------------
def refinement_figure(curve: Sequence[dict[str, Any]]):
    import matplotlib.ticker as mticker

    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    rounds = [int(c["round"]) for c in curve]
    rate = np.array([100 * c["success_rate"] for c in curve])
    if curve:
        lo = np.array([100 * c["success_ci95"][0] for c in curve])
        hi = np.array([100 * c["success_ci95"][1] for c in curve])
        a1.errorbar(rounds, rate, yerr=np.vstack([rate - lo, hi - rate]), fmt="o-",
                    capsize=3)
    a1.set(ylim=(0, 105), ylabel="success rate (%), Wilson 95% interval",
           title="success per pass")
    for key, style, label in (("median_excess_force", "s-", "median"),
                              ("p90_excess_force", "^--", "90th percentile")):
        pts = [(r, 100 * c[key]) for r, c in zip(rounds, curve, strict=True)
               if c.get(key) is not None]
        if pts:
            a2.plot(*zip(*pts, strict=True), style, label=label)
    a2.axhline(0, color="k", lw=0.8)
    a2.set(ylabel="excess force F/F* − 1 over successes (%)",
           title="excess per pass")
    if a2.get_legend_handles_labels()[0]:
        a2.legend(fontsize=8)
    for a in (a1, a2):
        a.set_xlabel("pass over the test stream (0: first pass, prequential)")
        a.xaxis.set_major_locator(mticker.MaxNLocator(integer=True))
        if rounds:
            a.set_xlim(min(rounds) - 0.4, max(rounds) + 0.4)
    return fig


REFINEMENT_CAPTION = (
    "table_recursive over repeated passes of the scored test objects, the table refined"
    " after every grasp. Pass 0 is its score in the methods table: each object was grasped"
    " with the table as it stood before that object refined it (prequential). Passes 1"
    " and later revisit objects the table has already learned from, so they show test-time"
    " adaptation, not generalisation. Left: success with its Wilson 95% interval; right:"
    " the excess force of the successes.")
