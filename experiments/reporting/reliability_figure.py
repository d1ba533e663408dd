"""The report's reliability figure and table: does a calibrated margin keep its promise?

A conformally calibrated learner promises to lift a share 1 − α of unseen objects. evaluate.py
records, for each base learner, the success and the median excess force on the test objects
at a few nominal levels 1 − α (``results["calibration"]["reliability"]``); this module draws
them against the promise and says in words where a learner falls short of it. Results files
written before calibration have no such block: every function here then draws or says
nothing, so that old reports and published blocks stay as they were.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from softgrasp.experiments.reporting.figures import _MARKERS, _plt
from softgrasp.experiments.scoring import CALIBRATED_ROWS, METHODS

TOLERANCE_POINTS = 3.0
"""A learner keeps its promise at a level if its success is at most this many percentage
points below the nominal 1 − α (or above it): the band the figure shades."""
JUDGED_LEVELS = (0.8, 0.95)
"""The nominal levels (inclusive) the tolerance is claimed for. Higher levels are drawn and
tabled but not judged: the claim does not cover them."""
CALIBRATED_VARIANTS: dict[str, tuple[str, ...]] = dict(CALIBRATED_ROWS)
"""Base learner -> its rows in ``results["methods"]`` (scoring.CALIBRATED_ROWS)."""
_KIND_GLOSSARY = {
    "calibrated": "BASE with its safety margin set by conformal calibration instead: the"
                  " margin at which a share 1 − α{level} of the calibration set (held-out"
                  " training labels) would have been lifted, fixed before the test stream.",
    "online": "BASE with adaptive conformal inference on the test stream: after each grasp"
              " the working miscoverage α_t steps towards the target α (down after a"
              " failure, so the margin grows; up after a success), and each object is scored"
              " with the margin as it stood before its own grasp (prequential).",
}
CALIBRATED_GLOSSARY: dict[str, str] = {
    row: _KIND_GLOSSARY[row.rsplit("_", 1)[1]].replace("BASE", base)
    for base, rows in CALIBRATED_VARIANTS.items() for row in rows}
"""The report glossary's entries for the calibrated rows; ``{level}`` is the run's
nominal level, filled where the results file has one."""
_LEVEL_EPS = 1e-9
"""Levels are floats from JSON: 0.95 must count as inside [0.8, 0.95]."""

RELIABILITY_CAPTION = (
    "Each learner's safety margin conformally calibrated on its training labels at each"
    " nominal level 1 − α (x), then used on the scored test objects. Left: the share of them"
    " lifted and held (y). On the diagonal the success equals the promise; the grey band is"
    f" the tolerance, up to {TOLERANCE_POINTS:.0f} percentage points below it; a point above"
    " the diagonal is conservative, one below the band breaks the promise. Right: the median"
    " excess force F/F* − 1 of the successes at the same levels, what the coverage costs in"
    " squeeze (a gap: no success at that level, so no excess). The dotted line marks the"
    " level of the methods table's `*_calibrated` rows."
    " The table under the figure gives each point as success / median excess.")


def reliability(results: dict[str, Any]) -> dict[str, Any] | None:
    """``results["calibration"]["reliability"]``, or None for a results file without one."""
    calibration = results.get("calibration") or {}
    rel = calibration.get("reliability") or None
    if rel is None or not rel.get("levels") or not rel.get("learners"):
        return None
    return rel


def learner_order(names: Any) -> list[str]:
    """``names`` in the methods table's order, unknown ones last in their own order: the
    figure, the table and the methods table then list learners alike."""
    names = list(names)
    known = [m for m in METHODS if m in names]
    return known + [m for m in names if m not in known]


def _pct_or_nan(values: list[float | None]) -> np.ndarray:
    """Fractions as percentages, None (no success, so no excess) as NaN: a gap in a line."""
    return np.array([math.nan if v is None else 100 * float(v) for v in values], dtype=float)


def nominal_level_pct(results: dict[str, Any]) -> float | None:
    """100 (1 − α) of the calibrated rows, None for a results file without calibration."""
    alpha = (results.get("calibration") or {}).get("alpha")
    return None if alpha is None else 100 * (1 - float(alpha))


def reliability_figure(results: dict[str, Any]):
    """Success and median excess against the nominal level, one line per learner; None when
    ``results`` holds no reliability block (a results file written before calibration)."""
    rel = reliability(results)
    if rel is None:
        return None
    plt = _plt()
    levels = 100 * np.asarray(rel["levels"], dtype=float)
    learners = rel["learners"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(13.0, 4.6))
    lows = [levels.min() - TOLERANCE_POINTS]
    for k, name in enumerate(learner_order(learners)):
        row = learners[name]
        style = {"marker": _MARKERS.get(name, "o"), "color": f"C{k}", "ms": 6, "lw": 1.4}
        label = f"{name} (n = {row.get('n', '?')})"
        success = _pct_or_nan(row["success_rate"])
        excess = _pct_or_nan(row["median_excess_force"])
        if len(success) != len(levels) or len(excess) != len(levels):
            raise ValueError(f"calibration.reliability: {name} has {len(success)} success and"
                             f" {len(excess)} excess values for {len(levels)} levels")
        a1.plot(levels, success, label=label, **style)
        a2.plot(levels, excess, label=label, **style)
        lows += [v for v in success if math.isfinite(v)]
    span = np.array([levels.min() - 2.5, 100.0])
    a1.fill_between(span, span - TOLERANCE_POINTS, span, color="0.88", zorder=0,
                    label=f"tolerance: up to {TOLERANCE_POINTS:.0f} points below")
    a1.plot(span, span, "k-", lw=0.9, label="success = nominal level")
    # Below the lowest point and the band, never under 0: a failing learner stays in view.
    a1.set_ylim(max(0.0, min(lows) - 3.0), 101.0)
    a1.set(xlim=tuple(span), xlabel="nominal level 1 − α (%)",
           ylabel="success rate on the test objects (%)",
           title="success against the promised coverage")
    # Symmetric log: a few percent and the rig's largest force (a level the calibration
    # cannot certify) on one axis, neither flattened.
    a2.set_yscale("symlog", linthresh=1.0)
    a2.axhline(0, color="k", lw=0.8)
    a2.set(xlim=tuple(span), xlabel="nominal level 1 − α (%)",
           ylabel="median excess force F/F* − 1 over successes (%)",
           title="what the coverage costs in squeeze")
    at = nominal_level_pct(results)
    if at is not None:
        for ax in (a1, a2):
            ax.axvline(at, color="0.4", lw=0.9, ls=":",
                       label=f"level of the calibrated rows ({at:g}%)")
    for ax in (a1, a2):
        ax.set_xticks(levels, [f"{v:g}" for v in levels])  # the measured levels, no others
    # One legend for both panels, beside them: inside, it would hide a learner's points
    # wherever they fall short.
    a2.legend(*a1.get_legend_handles_labels(), fontsize=8, loc="center left",
              bbox_to_anchor=(1.01, 0.5))
    fig.suptitle("calibrated learners: reliability against the nominal level 1 − α")
    return fig


def _level(v: float) -> str:
    """0.95 -> "95%", 0.995 -> "99.5%": a level as the table's header and the text say it."""
    return f"{100 * v:g}%"


def _cell_pct(v: float | None) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{100 * v:.1f}%"


def shortfall(results: dict[str, Any]) -> tuple[str, float, float] | None:
    """The largest shortfall of success below nominal over the judged levels, as (learner,
    level, points); None when no learner has a judged level. Negative points: every learner
    was at or above its promise."""
    rel = reliability(results)
    if rel is None:
        return None
    worst: tuple[str, float, float] | None = None
    lo, hi = JUDGED_LEVELS
    for name in learner_order(rel["learners"]):
        rates = rel["learners"][name]["success_rate"]
        for level, rate in zip(rel["levels"], rates, strict=True):
            if rate is None or not lo - _LEVEL_EPS <= level <= hi + _LEVEL_EPS:
                continue
            points = 100 * (level - rate)
            if worst is None or points > worst[2]:  # first in table order wins a tie
                worst = (name, float(level), points)
    return worst


def reliability_markdown(results: dict[str, Any]) -> list[str]:
    """The reliability table (a row per learner, a column per nominal level, each cell
    success / median excess) with a sentence on the largest shortfall below nominal; no
    lines for a results file without a reliability block."""
    rel = reliability(results)
    if rel is None:
        return []
    levels, learners = rel["levels"], rel["learners"]
    names = learner_order(learners)
    counts = ", ".join(f"{m} {learners[m].get('n', '?')}" for m in names)
    lines = ["Calibrated learners, success / median excess over F* on the test objects at each"
             f" nominal level 1 − α (test objects per learner: {counts}):", "",
             "| learner | " + " | ".join(_level(v) for v in levels) + " |",
             "|---|" + "---|" * len(levels)]
    for m in names:
        row = learners[m]
        cells = [f"{_cell_pct(s)} / {_cell_pct(x)}" for s, x in
                 zip(row["success_rate"], row["median_excess_force"], strict=True)]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    lines += ["", _shortfall_sentence(results), *_calibration_lines(results)]
    return lines


def _shortfall_sentence(results: dict[str, Any]) -> str:
    lo, hi = (_level(v) for v in JUDGED_LEVELS)
    worst = shortfall(results)
    if worst is None:
        return f"No learner was measured at a nominal level from {lo} to {hi}."
    name, level, points = worst
    if points > TOLERANCE_POINTS:
        return (f"The largest shortfall below nominal at levels {lo} to {hi}: {name} at"
                f" {_level(level)}, {points:.1f} percentage points (success"
                f" {_cell_pct(level - points / 100)}), more than the"
                f" {TOLERANCE_POINTS:.0f}-point tolerance.")
    said = (f"the largest shortfall is {name}'s {points:.1f} points at {_level(level)}"
            if points > 0 else "every learner reached its nominal level")
    return (f"No learner falls more than {TOLERANCE_POINTS:.0f} percentage points below"
            f" nominal at levels {lo} to {hi} ({said}).")


def _calibration_lines(results: dict[str, Any]) -> list[str]:
    """What each margin was calibrated on, from ``results["calibration"]["learners"]``: a
    coverage promise is only as good as the set it was calibrated on."""
    calibration = results.get("calibration") or {}
    how = calibration.get("learners") or {}
    said = [f"{m} on {how[m]['calibration_set']}" for m in learner_order(how)
            if how[m].get("calibration_set")]
    if not said:
        return []
    at = nominal_level_pct(results)
    level = "" if at is None else f" (the `*_calibrated` rows at 1 − α = {at:g}%)"
    return [f"Margins calibrated{level}: " + "; ".join(said) + "."]


def final_alpha_note(results: dict[str, Any], method: str) -> str:
    """Where the online row's α_t ended (``final_alpha``): how far adaptive conformal
    inference had to move from the target; empty for any other row."""
    final = (results["methods"].get(method) or {}).get("final_alpha")
    return "" if final is None else f" Here α_t ended at {_cell_pct(final)}."
