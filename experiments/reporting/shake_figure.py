"""The report's shake figure: what a margin over F* buys (DefGraspSim's shake test)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from softgrasp.envs.rig.shake import ShakeResult, ShakeSettings
from softgrasp.envs.rig.trial import GraspOutcome
from softgrasp.experiments.reporting.figures import _MARKERS, _plt
from softgrasp.experiments.scoring import METHODS, squeeze_force_n

SHAKE_CAPTION = (
    "Each marker is one successful grasp of a scored test object: the excess squeeze force"
    " of the method's command over the oracle's F* (x, symmetric log: linear within ±1%) and"
    " the largest peak acceleration the grasp then held (y; envs/rig/shake.py). Left: the palms"
    " shaken up and down with rising acceleration. Right: the same grasp made again and"
    " shaken along the palm faces (an inertial load in the rig's frame). The dashed curves"
    " are the rigid Coulomb bounds for a grasp at F* (1 + e), where F* was found against the"
    " lift's peak acceleration a_lift: vertical a = (1 + e)(g + a_lift) - g, horizontal"
    " a = sqrt(((1 + e)(g + a_lift))² - g²), as friction then carries m sqrt(g² + a²). A"
    " grasp at F* holds little more than the lift; a margin buys robustness roughly in"
    " proportion to it, and more sideways than up and down. The ladder stops at its top"
    " (dotted): a grasp there held everything tested. A grey cross is a grasp whose ladder"
    " diverged: the level the simulation reached, not where the grip gave way.")

_AXES = (("vertical", "accel_held_m_s2", "vertical_diverged"),
         ("horizontal", "lateral_accel_held_m_s2", "lateral_diverged"))


def _bound_m_s2(axis: str, excess_pct: np.ndarray, lift_accel_m_s2: float,
                gravity_m_s2: float) -> np.ndarray:
    """The rigid Coulomb bound on the acceleration held at F* (1 + e)."""
    capacity = (1 + excess_pct / 100) * (gravity_m_s2 + lift_accel_m_s2)
    if axis == "vertical":
        return capacity - gravity_m_s2
    return np.sqrt(np.maximum(capacity**2 - gravity_m_s2**2, 0.0))


def shake_figure(outcomes: dict[str, list[GraspOutcome]],
                 shakes: dict[str, list[ShakeResult]], oracle_n: Sequence[float],
                 lift_accel_m_s2: float, gravity_m_s2: float = 9.81,
                 max_accel_m_s2: float = ShakeSettings().max_accel_m_s2):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12.0, 5.0), sharey=True)
    f_star = np.asarray(oracle_n, dtype=float)
    for ax, (axis, field, diverged) in zip(axes, _AXES, strict=True):
        xs_all, lost = [], ([], [])
        for k, m in enumerate(n for n in METHODS if n in shakes):
            won = [i for i, o in enumerate(outcomes[m]) if o.success
                   and np.isfinite(getattr(shakes[m][i], field))]
            if not won:
                continue
            x = np.array([100 * (squeeze_force_n(outcomes[m][i]) / f_star[i] - 1) for i in won])
            y = np.array([getattr(shakes[m][i], field) for i in won])
            cut = np.array([getattr(shakes[m][i], diverged) for i in won])
            xs_all += list(x)
            lost[0].extend(x[cut])
            lost[1].extend(y[cut])
            ax.plot(x[~cut], y[~cut], _MARKERS.get(m, "o"), ms=4, color=f"C{k}", alpha=0.7,
                    label=m)
        if lost[0]:
            ax.plot(*lost, "x", ms=6, color="0.5", label="shake diverged (level reached)")
        if xs_all:
            e = np.linspace(min(min(xs_all), 0.0), max(xs_all), 200)
            bound = _bound_m_s2(axis, e, lift_accel_m_s2, gravity_m_s2)
            ax.plot(e, np.clip(bound, 0, max_accel_m_s2), "k--", lw=0.9,
                    label="rigid Coulomb bound")
            ax.set_xlim(min(-1.0, 1.5 * min(xs_all)), 1.5 * max(max(xs_all), 1.0))
        else:
            ax.text(0.5, 0.5, f"no {axis} shake test on this backend", ha="center",
                    transform=ax.transAxes)
        ax.axhline(max_accel_m_s2, color="0.6", lw=0.8, ls=":", label="top of the shake ladder")
        ax.set_xscale("symlog", linthresh=1.0)
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_ylim(0.0, 1.3 * max_accel_m_s2)  # nothing holds a negative acceleration
        ax.set(xlabel="excess squeeze force over F* (%, symmetric log)",
               title=f"{axis} shake")
    axes[0].set_ylabel("peak acceleration held (m/s², symmetric log)")
    axes[1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.suptitle("shake test: acceleration held against the margin over F*")
    return fig


def shake_divergence_markdown(results: dict[str, Any]) -> list[str]:
    """report.md's line on the shake tests that diverged (``shake_diverged_rate``): which
    methods, of how many successful grasps; none for results written before the field."""
    rates = {m: r["shake_diverged_rate"] for m, r in results["methods"].items()
             if r.get("shake_diverged_rate") is not None}
    if not rates:
        return []
    hit = {m: rate for m, rate in rates.items() if rate > 0}
    if not hit:
        return ["No shake test diverged: every acceleration held above is where a grip gave"
                " way or the ladder's top.", ""]
    counts = []
    for m, rate in hit.items():
        won = round(results["methods"][m]["success_rate"] * results["methods"][m]["n"])
        counts.append(f"{m} {round(rate * won)} of {won}")
    return ["Shake tests that diverged, by method (of its successful grasps): "
            + ", ".join(counts) + ". Their accelerations are left out of the shake columns;"
            " per_object.csv gives the level each reached and which ladder diverged.", ""]
