"""The evaluation report: plots (matplotlib, PNG), report.md and the terminal summary."""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from envs.files import atomic_write_bytes, atomic_write_text
from envs.oracle_labels import OracleLabel
from envs.trial import GraspOutcome
from evaluation.scoring import METHODS

_FIG5_OBJECTS = 4
_DPI = 110


def save_figure(fig, path: Path) -> str:
    """Lay out, render to PNG and write ``fig`` atomically; close it; return the file name."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=_DPI)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path.name


def write_report(out: Path, results: dict[str, Any], labels: Sequence[OracleLabel],
                 d_true: Sequence[float], commands: dict[str, list[float]],
                 oracle: Sequence[float], outcomes: dict[str, list[GraspOutcome]]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plots = {}
    # The paper's Fig. 5: force against displacement with the fitted D, soft to stiff.
    fig, (ax, ax_err) = plt.subplots(1, 2, figsize=(10, 3.8))
    order = np.argsort([lab.observation[1] for lab in labels])
    picks = order[np.linspace(0, len(order) - 1, min(_FIG5_OBJECTS, len(order))).astype(int)]
    for i in picks:
        lab = labels[i]
        if not lab.probe:
            continue
        x = 1e3 * np.asarray(lab.probe["displacements_m"])
        f = np.asarray(lab.probe["forces_n"])
        d = float(lab.observation[1])
        (line,) = ax.plot(x, f, "o", label=f"D = {d:.0f} N/m ({lab.spec.shape})")
        xs = np.linspace(0, x.max(), 20)
        ax.plot(xs, f.mean() + d * (xs - x.mean()) / 1e3, "-", color=line.get_color())
    ax.set(xlabel="displacement x (mm)", ylabel="force f (N)", title="f = D·x (Fig. 5)")
    ax.legend(fontsize=7)
    meas = np.array([lab.observation[1] for lab in labels])
    err = 100 * (meas / np.asarray(d_true) - 1)
    ax_err.plot(d_true, err, "o", ms=4)
    ax_err.axhline(0, color="k", lw=0.8)
    ax_err.set(xscale="log", xlabel="true D (N/m)", ylabel="D error (%)",
               title="deformability error")
    plots["deformability"] = save_figure(fig, out / "deformability.png")

    # Command against F* per method.
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    for m in METHODS:
        if m in commands:
            ax.plot(oracle, commands[m], "o", ms=3, label=m)
    lim = [min(oracle) * 0.8, max(max(v) for v in commands.values()) * 1.1]
    ax.plot(lim, lim, "k-", lw=0.8, label="F = F*")
    ax.set(xscale="log", yscale="log", xlabel="oracle F* (N)", ylabel="command (N)",
           title="command against F*")
    ax.legend(fontsize=7)
    plots["commands"] = save_figure(fig, out / "commands.png")

    # Success and excess per method.
    methods = results["methods"]
    names = [m for m in METHODS if m in methods]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    rate = [100 * methods[m]["success_rate"] for m in names]
    ci = np.array([[100 * (methods[m]["success_rate"] - methods[m]["success_ci95"][0]),
                    100 * (methods[m]["success_ci95"][1] - methods[m]["success_rate"])]
                   for m in names]).T
    a1.bar(names, rate, yerr=ci, capsize=3)
    a1.set(ylabel="success (%)", ylim=(0, 105), title="success rate, 95% interval")
    med = [100 * (methods[m]["median_excess_force"] or 0) for m in names]
    p90 = [100 * (methods[m]["p90_excess_force"] or 0) for m in names]
    xs = np.arange(len(names))
    a2.bar(xs - 0.2, med, 0.4, label="median")
    a2.bar(xs + 0.2, p90, 0.4, label="90th percentile")
    a2.set_xticks(xs, names)
    a2.set(ylabel="excess force F/F* - 1 (%)", title="excess force over successes")
    a2.legend(fontsize=8)
    for a in (a1, a2):
        a.tick_params(axis="x", rotation=35, labelsize=7)
    plots["methods"] = save_figure(fig, out / "methods.png")

    # The recursive refinement curve.
    curve = results["refinement_curve"]
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    rounds = [c["round"] for c in curve]
    ax.plot(rounds, [100 * c["success_rate"] for c in curve], "o-", label="success (%)")
    ax.plot(rounds, [100 * (c["median_excess_force"] or 0) for c in curve], "s--",
            label="median excess (%)")
    ax.set(xlabel="refinement round on the test stream", title="recursive refinement")
    ax.legend(fontsize=8)
    plots["refinement"] = save_figure(fig, out / "refinement.png")

    c = results["counts"]
    pr = results["probe"]
    md = ["# softgrasp evaluation", "",
          f"Run `{results['run']}` on test objects from `{results['objects']}`"
          f" ({results['backend']} backend): {c['requested']} requested, {c['scored']} scored,"
          f" {c['infeasible']} infeasible, {c['probe_failed']} whose probe failed.", "",
          *[f"- not scored: {e['shape']} `{e['object']}`: {e['reason']}"
            for e in c["excluded"]],
          "", methods_table_markdown(results), "",
          *[f"- {name} not evaluated: {why}" for name, why in results["methods_skipped"].items()],
          "", f"table_recursive is scored {results['table_recursive_scoring']}.", "",
          f"Probe over {pr['n']} probed objects: |D error| median {_pct(pr['median_abs_d_error'])},"
          f" 90th percentile {_pct(pr['p90_abs_d_error'])}, maximum"
          f" {_pct(pr['max_abs_d_error'])}; above 10%: {_pct(pr['share_abs_d_error_above_10pct'])}"
          f" of objects, above 50%: {_pct(pr['share_abs_d_error_above_50pct'])}."
          f" Queries outside the table's hull: {100 * results['outside_table_hull_rate']:.0f}%.",
          "", "## Deformability (the paper's Fig. 5) and its error", "",
          f"![deformability]({plots['deformability']})", "",
          "## Command against the oracle", "", f"![commands]({plots['commands']})", "",
          "## Success and excess force", "", f"![methods]({plots['methods']})", "",
          "## Recursive refinement", "", f"![refinement]({plots['refinement']})", ""]
    path = out / "report.md"
    atomic_write_text(path, "\n".join(md))
    return path


def _pct(v: float | None) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.1f}%"


def methods_table_markdown(results: dict[str, Any], timing: bool = True) -> str:
    """The methods table of report.md and of the README (generated, never typed).

    ``timing=False`` leaves out the decision time, the one column a rerun cannot repeat.
    """
    rows = ["| method | success | 95% interval | median excess | p90 excess | max excess |"
            " slip | drop | crush |" + (" decision |" if timing else ""),
            "|---|---|---|---|---|---|---|---|---|" + ("---|" if timing else "")]
    for m in METHODS:
        r = results["methods"].get(m)
        if r is None:
            continue
        lo, hi = r["success_ci95"]
        rows.append(f"| {m} | {_pct(r['success_rate'])} | {_pct(lo)}–{_pct(hi)} |"
                    f" {_pct(r['median_excess_force'])} | {_pct(r['p90_excess_force'])} |"
                    f" {_pct(r['max_excess_force'])} |"
                    f" {_pct(r['slip_rate'])} | {_pct(r['drop_rate'])} |"
                    f" {_pct(r['crush_rate'])} |"
                    + (f" {1e3 * r['decision_time_s']:.2f} ms |" if timing else ""))
    return "\n".join(rows)


def print_summary(results: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    c = results["counts"]
    t = Table(title=f"{c['scored']} of {c['requested']} test objects from {results['objects']}"
                    f" scored ({c['requested'] - c['scored']} not: see report.md)")
    for col in ("method", "success", "95% CI", "median excess", "p90 excess", "slip", "drop",
                "crush", "decision ms"):
        t.add_column(col, justify="right" if col != "method" else "left")
    for m in METHODS:
        r = results["methods"].get(m)
        if r is None:
            continue
        lo, hi = r["success_ci95"]
        t.add_row(m, _pct(r["success_rate"]), f"{_pct(lo)}–{_pct(hi)}",
                  _pct(r["median_excess_force"]), _pct(r["p90_excess_force"]),
                  _pct(r["slip_rate"]), _pct(r["drop_rate"]), _pct(r["crush_rate"]),
                  f"{1e3 * r['decision_time_s']:.2f}")
    Console(width=max(Console().width, 120)).print(t)
