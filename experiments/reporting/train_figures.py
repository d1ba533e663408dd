"""train.py's figures: the learning curves of the learning table and of the SB3 agent, and
the dependence of F* on D and friction across the training labels.

One figure, ``learning_curve.png`` in the run directory, two rows: the table (held-out
success and excess against the number of oracle labels in it) and the SB3 agent (its
success and its reward over the environment trials of its training). Each quantity has its
own labelled axis: a rate, an excess and a reward do not share a scale.

``dependence.png``: what the paper claims the force follows, F*/W against the measured
deformability and against friction (and the palm travel against D under displacement
control), one point per feasible training label.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from softgrasp.envs.labels.oracle_labels import OracleLabel, feasible
from softgrasp.envs.util.validation import check_choice
from softgrasp.experiments.reporting.report import save_figure

LEARNING_CURVE_FILE = "learning_curve.png"
_CAPTION = (
    "Top: the learning table built from the first n training labels, scored on training"
    " labels held out of it (success: its command reached F*; excess: the median F/F* − 1)."
    "\nBottom: the SB3 agent during training, each point averaged over its most recent"
    " episodes (success rate and mean reward per grasp; the reward pays a held lift and"
    " charges the force used).")


def read_sb3_progress(path: Path | None) -> list[dict[str, float]]:
    """sb3_progress.csv's rows as floats, one per timestep count (the last row written for
    a count wins: the final row repeats the last periodic one)."""
    if path is None or not Path(path).is_file():
        return []
    with Path(path).open() as fh:
        rows = list(csv.DictReader(fh))
    by_step: dict[float, dict[str, float]] = {}
    for r in rows:
        try:
            row = {k: float(v) for k, v in r.items() if v not in (None, "")}
        except ValueError:
            continue
        if "timesteps" in row:
            by_step[row["timesteps"]] = row
    return [by_step[t] for t in sorted(by_step)]


def learning_curves_figure(table_rows: list[dict], sb3_rows: list[dict[str, float]]):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker as mticker

    fig, axes = plt.subplots(2, 2, figsize=(10, 6.8))
    (t_succ, t_exc), (s_succ, s_rew) = axes
    if table_rows:
        n = [r["labels"] for r in table_rows]
        t_succ.plot(n, [100 * r["success_rate"] for r in table_rows], "o-", color="C0")
        t_exc.plot(n, [100 * r["median_excess_force"] for r in table_rows], "s-", color="C1")
        for ax in (t_succ, t_exc):
            ax.set_xscale("log")
            ax.xaxis.set_major_locator(mticker.FixedLocator(n))
            ax.xaxis.set_major_formatter(mticker.FuncFormatter(lambda v, _p: f"{v:g}"))
            ax.xaxis.set_minor_formatter(mticker.NullFormatter())
        t_exc.axhline(0, color="k", lw=0.8)
    else:
        for ax in (t_succ, t_exc):
            _empty(ax, "no table curve (trained without the table,\nor too few labels)")
    t_succ.set(ylim=(0, 105) if table_rows else None, ylabel="held-out success, F ≥ F* (%)",
               title="learning table: held-out success")
    t_exc.set(ylabel="held-out median excess F/F* − 1 (%)",
              title="learning table: held-out excess")
    for ax in (t_succ, t_exc):
        ax.set_xlabel("oracle labels in the table" + (" (log scale)" if table_rows else ""))

    steps = [r["timesteps"] for r in sb3_rows]
    if sb3_rows and "success_rate" in sb3_rows[0]:
        s_succ.plot(steps, [100 * r["success_rate"] for r in sb3_rows], "o-", color="C2")
    else:
        _empty(s_succ, "no SB3 training progress\n(trained without sb3?)")
    if sb3_rows and "mean_reward" in sb3_rows[0]:
        s_rew.plot(steps, [r["mean_reward"] for r in sb3_rows], "o-", color="C3")
    else:
        _empty(s_rew, "no SB3 training progress\n(trained without sb3?)")
    s_succ.set(ylim=(0, 105) if sb3_rows else None, ylabel="success rate, recent episodes (%)",
               title="SB3 agent: success while training")
    s_rew.set(ylabel="mean reward per grasp, recent episodes", title="SB3 agent: reward")
    for ax in (s_succ, s_rew):
        ax.set_xlabel("environment trials (grasps) in RL training")
        if sb3_rows:
            ax.xaxis.set_major_locator(mticker.MaxNLocator(integer=True, nbins=6))
        if len(steps) == 1:
            ax.set_xlim(steps[0] - 1, steps[0] + 1)
    fig.text(0.01, 0.005, _CAPTION, fontsize=7.5, va="bottom", ha="left", wrap=True)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return fig


def _empty(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=8,
            color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])


def plot_learning_curves(run: Path, table_rows: list[dict], sb3_csv: Path | None) -> Path:
    """Draw the run's learning curves into ``run / "learning_curve.png"``; return its path.

    ``table_rows``: train.py's ``table_learning_curve`` rows (``labels``,
    ``median_excess_force``, ``success_rate``); ``sb3_csv``: the agent's sb3_progress.csv,
    or None (not trained).
    """
    rows = [r for r in table_rows if all(math.isfinite(float(r.get(k, math.nan)))
                                        for k in ("labels", "median_excess_force",
                                                  "success_rate"))]
    fig = learning_curves_figure(rows, read_sb3_progress(sb3_csv))
    out = Path(run) / LEARNING_CURVE_FILE
    save_figure(fig, out, layout=False)
    return out


DEPENDENCE_FILE = "dependence.png"
CONTROL_MODES = ("force", "displacement")
_MM_PER_M = 1000.0
_TINY_WEIGHT_N = 1e-12
"""Guards F*/W against a zero weight reading (a probe that failed is not feasible anyway)."""
_DEPENDENCE_CAPTION = (
    "The dependence the paper claims, across the track's {n} feasible training labels{left}:"
    " F*/W is the oracle's minimum squeeze force per palm over the measured weight, D the"
    " probe's measured deformability (log scale), each point one object coloured by its"
    " shape. {friction}{travel}")
_FRICTION_MEASURED = ("Friction: filled, the slip probe's estimate the robot observes;"
                      " hollow, the object's true μ (a grey line joins the pair).")
_FRICTION_TRUE = ("Friction: the object's true μ (hollow), which this track's robot does not"
                  " observe.")
_TRAVEL = (" Right: each palm's travel at F* against D (log-log), what displacement control"
           " commands.")


def dependence_figure(labels, observation_names, control_mode: str = "force"):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    names = tuple(observation_names)
    good = feasible(labels)
    obs = np.array([np.asarray(lab.observation, dtype=float) for lab in good]).reshape(
        len(good), len(names))
    weight_n = obs[:, names.index("weight_n")]
    d = obs[:, names.index("deformability_n_per_m")]
    ratio = np.array([lab.force_n for lab in good]) / np.maximum(weight_n, _TINY_WEIGHT_N)
    shapes = sorted({lab.spec.shape for lab in good})
    colour = {s: f"C{i % 10}" for i, s in enumerate(shapes)}
    of_shape = {s: np.array([lab.spec.shape == s for lab in good], dtype=bool) for s in shapes}
    travel = control_mode == "displacement"

    fig, axes = plt.subplots(1, 3 if travel else 2, figsize=(14.5 if travel else 10, 4.6))
    ax_d, ax_mu = axes[0], axes[1]
    for s in shapes:
        m = of_shape[s]
        ax_d.scatter(d[m], ratio[m], s=22, color=colour[s], label=s)
    ax_d.set(xscale="log", xlabel="measured deformability D (N/m, log scale)",
             ylabel="F*/W (force per palm / weight)", title="F*/W against D")

    true_mu = np.array([lab.spec.friction for lab in good])
    measured = "friction" in names
    handles = [Line2D([], [], ls="", marker="o", color=colour[s], label=s) for s in shapes]
    if measured:
        est_mu = obs[:, names.index("friction")]
        ax_mu.plot(np.vstack([est_mu, true_mu]), np.vstack([ratio, ratio]), color="0.75",
                   lw=0.7, zorder=1)
        for s in shapes:
            m = of_shape[s]
            ax_mu.scatter(est_mu[m], ratio[m], s=22, color=colour[s], zorder=3)
        handles.append(Line2D([], [], ls="", marker="o", color="k", label="μ measured (probe)"))
    for s in shapes:
        m = of_shape[s]
        ax_mu.scatter(true_mu[m], ratio[m], s=30, facecolors="none", edgecolors=colour[s],
                      zorder=2)
    handles.append(Line2D([], [], ls="", marker="o", mfc="none", color="k", label="μ true"))
    mu_label = "friction coefficient μ (–)"
    if good and np.ptp(true_mu) == 0:
        mu_label += f"\nevery label has μ = {true_mu[0]:g}: no friction dependence can show"
    ax_mu.set(xlabel=mu_label, ylabel="F*/W (force per palm / weight)",
              title="F*/W against friction")
    ax_mu.legend(handles=handles, fontsize=7.5, loc="best")

    if travel:
        ax_t = axes[2]
        palm_mm = np.array([lab.palm_travel_m for lab in good]) * _MM_PER_M
        for s in shapes:
            m = of_shape[s] & (palm_mm > 0)
            ax_t.scatter(d[m], palm_mm[m], s=22, color=colour[s])
        ax_t.set(xscale="log", yscale="log", xlabel="measured deformability D (N/m, log scale)",
                 ylabel="palm travel at F* (mm, log scale)", title="palm travel against D")
    if not good:
        for ax in axes:
            _empty(ax, "no feasible training label")
    else:
        ax_d.legend(fontsize=7.5, loc="best", title="shape", title_fontsize=7.5)
    n_left = len(labels) - len(good)
    caption = _DEPENDENCE_CAPTION.format(
        n=len(good), left=f" ({n_left} infeasible left out)" if n_left else "",
        friction=_FRICTION_MEASURED if measured else _FRICTION_TRUE,
        travel=_TRAVEL if travel else "")
    fig.text(0.01, 0.005, caption, fontsize=7.5, va="bottom", ha="left", wrap=True)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    return fig


def plot_dependence(run_dir: Path, labels: Sequence[OracleLabel],
                    observation_names: Sequence[str], control_mode: str = "force") -> Path:
    """Draw F*/W against the measured D and against friction (and, for displacement
    control, the palm travel against D) across the training ``labels`` into
    ``run_dir / "dependence.png"``; return its path."""
    check_choice("control_mode", control_mode, CONTROL_MODES)
    missing = [k for k in ("weight_n", "deformability_n_per_m") if k not in observation_names]
    if missing:
        raise ValueError(f"observation names {tuple(observation_names)} lack {missing}:"
                         " the dependence plot needs the measured weight and D")
    out = Path(run_dir) / DEPENDENCE_FILE
    save_figure(dependence_figure(labels, observation_names, control_mode), out, layout=False)
    return out
