"""train.py's figure: the learning curves of the learning table and of the SB3 agent.

One figure, ``learning_curve.png`` in the run directory, two rows: the table (held-out
success and excess against the number of oracle labels in it) and the SB3 agent (its
success and its reward over the environment trials of its training). Each quantity has its
own labelled axis: a rate, an excess and a reward do not share a scale.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from evaluation.report import save_figure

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
