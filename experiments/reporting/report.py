"""The evaluation report: report.md with its figures (PNG), and the terminal summary.

report.md explains itself: a headline (the best method, the learning table against SB3, what
was left out), a preamble (what was run, on which objects, which were left out and why), a
glossary of the methods and metrics, the methods table, and each figure (:mod:`figures`, and
:mod:`reliability_figure` for a run with calibrated learners) with a caption saying what it
shows and how to read it. Paths are relative: figures by file name, next to report.md; the
run as results.json gives it.
"""

from __future__ import annotations

import io
import math
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from softgrasp.envs.labels.oracle_labels import OracleLabel
from softgrasp.envs.rig.trial import GraspOutcome
from softgrasp.envs.util.files import atomic_write_bytes, atomic_write_text
from softgrasp.experiments.reporting import figures
from softgrasp.experiments.reporting.reliability_figure import (
    CALIBRATED_GLOSSARY,
    RELIABILITY_CAPTION,
    final_alpha_note,
    nominal_level_pct,
    reliability_figure,
    reliability_markdown,
)
from softgrasp.experiments.reporting.shake_figure import shake_divergence_markdown
from softgrasp.experiments.scoring import METHODS

_DPI = 110

METHOD_GLOSSARY: dict[str, str] = {
    "table_nearest": "the paper's learning table, looked up by nearest neighbour: the F*/W"
                     " of the training label whose keys (weight, D, x-extent; log scale,"
                     " standardised) are closest, times the measured weight, times"
                     " (1 + safety margin).",
    "table_interpolated": "the same table, inverse-distance interpolated between the k"
                          " nearest training labels, with the same safety margin.",
    "table_recursive": "the table refined after every grasp on the test stream (a failure"
                       " raises the stored force around the query, a success lowers it"
                       " towards the largest known failure). How it is scored: {scoring}.",
    "sb3": "a Stable-Baselines3 agent whose deterministic policy maps the probe observation"
           " to a squeeze force; warm-started by regression on the oracle labels, then"
           " trained by reinforcement learning in the env.",
    "sb3_warm_start": "the same SB3 agent before its first RL trial (the warm start alone):"
                      " what RL changed is the difference between this row and sb3's.",
    "supervised": "learning without RL: a small MLP fitted on the same oracle labels as the"
                  " table, log features to log(F*/W) (log x* in displacement control), times"
                  " (1 + the table's safety margin).",
    "coulomb_baseline": "the rigid two-palm Coulomb estimate W (1 + a_max/g) / (2 μ_nominal)"
                        " from the measured weight W and the family's documented friction"
                        " μ_nominal{mu}.",
    "coulomb_probed": "the same Coulomb estimate with the probed friction μ̂ in place of"
                      " μ_nominal (only where the track probes friction).",
    "weight_ratio": "one number times the weight: the median training F*/W{ratio} times the"
                    " measured weight, times (1 + the table's safety margin).",
    "fos_baseline": "DefGraspSim's factor of safety: total squeeze FOS·W/μ_nominal with"
                    " FOS = 1 + log10(E)/10, E ≈ D·L/A estimated from the measured D and the"
                    " extents; half on each palm.",
    "max_force": "always the largest command the action space allows: never too little,"
                 " always too much.",
}
METHOD_GLOSSARY.update(CALIBRATED_GLOSSARY)
"""What each method commands (softgrasp.experiments.baselines and softgrasp.experiments.scoring
say how; the calibrated rows' entries are reliability_figure's, next to their table)."""

METRIC_GLOSSARY: dict[str, str] = {
    "F*": "the oracle's minimum lifting force: the smallest squeeze force per palm that"
          " lifted and held the object, found by iterative lifting (raise the force"
          " geometrically until a lift holds, then narrow the bracket to the oracle's"
          " tolerance) on the object itself.",
    "success": "the grasp trial with the method's command lifted the object by h and held it"
               " (no slip, drop or crush). The success rate is over the scored objects.",
    "95% interval": "the Wilson score interval of the success rate (sensible at 0% and 100%,"
                    " unlike the normal approximation).",
    "excess": "F/F* − 1, the commanded force F over the oracle's F*, minus one, over the"
              " successful grasps only (a failure has no excess to report); median, 90th"
              " percentile and maximum. 0% is the oracle; the tables add their safety"
              " margin on top of the F* they store.",
    "D": "deformability, N/m: the probe's least-squares slope of squeeze force over"
         " compression, f = D·x + f0, from a light touch and a few known forces.",
    "|D error|": "|D/D_true − 1|, D_true being the object lattice's exact static stiffness"
                 " (what a perfect probe would measure).",
    "outside hull": "the share of test queries whose table keys lie outside the convex hull"
                    " of the table's training keys: there the table extrapolates.",
    "decision": "the median wall time of one method's decision (observation to command) on"
                " this machine; the one number a rerun does not repeat.",
    "slip / drop / crush / diverged": "the failures of a trial: slipped (rose but trails the"
                                      " palms), dropped (rose less than half of h), crushed"
                                      " (squeeze strain beyond the object's limit while"
                                      " held), diverged (the simulation blew up).",
    "infeasible": "a test object no force up to the oracle's cap lifted, or one crushed at"
                  " or below its lowest success: it has no F* and is not scored.",
    "probe failure": "the probe itself failed (the simulation diverged): no observation,"
                     " not scored.",
}


def save_figure(fig, path: Path, layout: bool = True) -> str:
    """Lay out (unless ``layout=False``: the figure is laid out already), render to PNG and
    write ``fig`` atomically; close it; return the file name."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    if layout:
        fig.tight_layout()
    fig.savefig(buf, format="png", dpi=_DPI)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path.name


def write_report(out: Path, results: dict[str, Any], labels: Sequence[OracleLabel],
                 d_true: Sequence[float], commands: dict[str, list[float]],
                 oracle: Sequence[float], outcomes: dict[str, list[GraspOutcome]],
                 more: Sequence[tuple[str, str, str]] = ()) -> Path:
    """report.md and its figures in ``out``; ``labels``, ``d_true``, ``commands``, ``oracle``
    and ``outcomes`` list the scored objects in one order. ``more``: further figures already
    saved in ``out``, as (title, file name, caption)."""
    checks = figures.check_probes(labels, d_true)
    made = [
        ("Deformability: typical probes (the paper's Fig. 5) and the probe's error",
         save_figure(figures.deformability_figure(labels, checks), out / "deformability.png"),
         figures.DEFORMABILITY_CAPTION.format(n=len(figures.fig5_picks(checks)),
                                              r2=figures.MIN_R_SQUARED,
                                              typ=100 * figures.TYPICAL_D_ERROR),
         atypical_markdown(checks)),
        ("Each method's command against the oracle",
         save_figure(figures.commands_figure(commands, oracle, outcomes),
                     out / "commands.png"), figures.COMMANDS_CAPTION, []),
        ("Success and excess force per method",
         save_figure(figures.methods_figure(results), out / "methods.png"),
         figures.METHODS_CAPTION, []),
        *_reliability_made(out, results),
        ("Recursive refinement on the test stream",
         save_figure(figures.refinement_figure(results["refinement_curve"]),
                     out / "refinement.png"), figures.REFINEMENT_CAPTION, []),
        *[(title, name, caption, []) for title, name, caption in more],
    ]
    md = ["# softgrasp evaluation", "", *headline_markdown(results), "",
          *preamble_markdown(results), "",
          "## Results", "", methods_table_markdown(results), "",
          "*Table. One row per method over the scored test objects; success with its Wilson"
          " 95% interval, excess F/F* − 1 over the successes, failure rates by kind and the"
          " median decision time (see the glossary).*", "",
          *shake_divergence_markdown(results), *probe_markdown(results), ""]
    for k, (title, name, caption, extra) in enumerate(made, 1):
        md += [f"## Figure {k}. {title}", "", f"![Figure {k}]({name})", "",
               f"*Figure {k}. {caption}*", ""]
        if extra:
            md += [*extra, ""]
    md += ["## Glossary", "", *glossary_markdown(results), ""]
    path = out / "report.md"
    atomic_write_text(path, "\n".join(md))
    return path


def _reliability_made(out: Path, results: dict[str, Any]) -> list[tuple]:
    """The reliability figure as write_report lists them; none for a run without calibration."""
    fig = reliability_figure(results)
    return [] if fig is None else [
        ("Calibrated learners: success and excess against the nominal level",
         save_figure(fig, out / "reliability.png"), RELIABILITY_CAPTION,
         reliability_markdown(results))]


def method_order(results: dict[str, Any]) -> list[str]:
    """The rows of ``results["methods"]`` in METHODS' order (the figures' too), then any row
    METHODS does not know, in the file's order: a newer evaluate.py's row is shown, not
    dropped."""
    ms = results["methods"]
    return [m for m in METHODS if m in ms] + [m for m in ms if m not in METHODS]


LEARNING_TABLE = "table_interpolated"
"""The paper's learning table as the headline compares it with SB3."""
SB3 = "sb3"
_NAMED_EXCLUSIONS = 5
"""Up to this many left-out objects the headline names each; beyond, it counts them by reason
(the preamble's table names every one)."""


def headline_markdown(results: dict[str, Any]) -> list[str]:
    """report.md's opening paragraph, three sentences from ``results``: the best method, the
    learning table against SB3, and what was left out and why."""
    return [" ".join((_best_sentence(results), _learners_sentence(results),
                      _left_out_sentence(results)))]


def _lifted(r: dict[str, Any], force: str = "F*") -> str:
    """"29 of 30 (96.7%) at a median 5.0% above F*": one method's success and excess."""
    won = round(r["success_rate"] * r["n"])
    text = f"{won} of {r['n']} ({_pct(r['success_rate'])})"
    x = r.get("median_excess_force")
    return text if x is None else text + f" at a median {_pct(x)} above {force}"


def _best_sentence(results: dict[str, Any]) -> str:
    """The method with the highest success rate, ties broken by the lower median excess."""
    ms, n = results["methods"], results["counts"]["scored"]
    if not ms:
        return f"No method was scored ({n} of {results['counts']['requested']} objects scored)."

    table_order = method_order(results)

    def rank(m: str) -> tuple[float, float, int]:
        x = ms[m].get("median_excess_force")
        return -ms[m]["success_rate"], math.inf if x is None else x, table_order.index(m)

    best = min(ms, key=rank)
    if ms[best]["success_rate"] == 0:
        return f"None of the {len(ms)} methods run lifted any of the {n} scored objects."
    return (f"Of the {len(ms)} methods run, {best} lifted the most scored test objects at the"
            f" least excess: {_lifted(ms[best], 'the minimum lifting force F*')} (ranked by"
            " success rate, ties broken by the lower median excess F/F* − 1).")


def _learners_sentence(results: dict[str, Any]) -> str:
    """The learning table and SB3 side by side, each with its success and median excess."""
    ms = results["methods"]
    table, sb3 = ms.get(LEARNING_TABLE), ms.get(SB3)
    said = [f"{name} ({m}) " + (f"lifted {_lifted(ms[m])}" if m in ms else "was not evaluated")
            for name, m in (("the learning table", LEARNING_TABLE), ("SB3", SB3))]
    said[0] = said[0][0].upper() + said[0][1:]
    if table is None or sb3 is None:
        return f"{said[0]}, and {said[1]}, so the two cannot be compared here."
    more = round(sb3["success_rate"] * sb3["n"]) - round(table["success_rate"] * table["n"])
    lifted = (f"{abs(more)} {'more' if more > 0 else 'fewer'} object{'s' * (abs(more) != 1)}"
              " than the table" if more else "as many objects as the table")
    xs, xt = sb3.get("median_excess_force"), table.get("median_excess_force")
    if xs is None or xt is None:  # one of them lifted nothing: no excess to compare
        excess = ""
    elif xs == xt:
        excess = " at the same median excess"
    else:
        excess = (f" at a median excess {100 * abs(xs - xt):.1f} percentage points"
                  f" {'higher' if xs > xt else 'lower'}")
    return f"{said[0]}, and {said[1]}: SB3 lifted {lifted}{excess}."


def _left_out_sentence(results: dict[str, Any]) -> str:
    """Requested against scored, each excluded object with its reason, and methods_skipped."""
    c = results["counts"]
    excluded = c.get("excluded", [])
    if not excluded:
        text = f"All {c['requested']} requested objects were scored"
    else:
        text = (f"{c['scored']} of {c['requested']} requested objects were scored, and"
                f" {len(excluded)} left out")
        if len(excluded) <= _NAMED_EXCLUSIONS:
            text += ": " + _and([f"`{e['object']}` ({e['shape']}, {e['reason']})"
                                 for e in excluded])
        else:
            why = Counter(_reason_kind(e["reason"]) for e in excluded)
            text += (" (" + ", ".join(f"{k}: {n}" for k, n in why.most_common())
                     + "; the table below names each)")
    skipped = results.get("methods_skipped") or {}
    if not skipped:
        return text + "; every method was run."
    # A reason's own semicolon would read as this sentence's next clause.
    return text + "; " + "; ".join(f"{m} was not run because {str(why).replace('; ', ': ')}"
                                   for m, why in skipped.items()) + "."


def _and(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def preamble_markdown(results: dict[str, Any]) -> list[str]:
    """What was run and on what; how many test objects were left out, and why."""
    c = results["counts"]
    excluded = c.get("excluded", [])
    sb3_on = results.get("sb3_trained_on")
    wall = results.get("wall_time_s")
    trained = results.get("trained_backend", results["backend"])
    on = (" backend of its config" if trained == results["backend"]
          else f" backend (trained on {trained}: evaluate.py --backend)")
    lines = [f"Run `{results['run']}`, evaluated on the {results['backend']}" + on
             + (f" (its SB3 agent trained on {sb3_on})" if sb3_on else "")
             + f", on test objects from `{results['objects']}`"
             + (f", in {wall:.0f} s" if isinstance(wall, int | float) else "") + "."
             " The run's training curves are `learning_curve.png` in the run directory;"
             " every object's numbers are in `per_object.csv` next to this report; the"
             " methods and terms (excess, F*, D, hull, decision, ...) are defined in the"
             " [glossary](#glossary) at the end.", "",
             f"- requested: {c['requested']} test objects",
             f"- scored: {c['scored']} (a finite oracle F*: some force lifted and held them)",
             f"- infeasible: {c['infeasible']} (probed, but no force lifted them)",
             f"- probe failures: {c['probe_failed']} (no observation to decide from)"]
    lines += [f"- {k.replace('_', ' ')}: {v}" for k, v in c.items()
              if k not in ("requested", "scored", "infeasible", "probe_failed", "excluded")
              and isinstance(v, int | float)]
    lines.append("")
    if excluded:
        why = Counter(_reason_kind(e["reason"]) for e in excluded)
        lines += [f"{len(excluded)} of {c['requested']} objects were excluded from scoring ("
                  + ", ".join(f"{n} {k}" for k, n in why.most_common()) + "):", "",
                  "| object | shape | reason |", "|---|---|---|",
                  *[f"| `{e['object']}` | {e['shape']} | {_cell(e['reason'])} |"
                    for e in excluded]]
    else:
        lines.append(f"No object was excluded: all {c['requested']} were scored.")
    skipped = results.get("methods_skipped") or {}
    if skipped:
        lines += ["", *[f"- {m} was not evaluated: {why}" for m, why in skipped.items()]]
    prov = results.get("provenance") or {}
    if prov.get("commands"):
        lines += ["", "Made by (train, then evaluate), at commit"
                  f" `{prov.get('commit', 'unknown')}`"
                  + (" with uncommitted changes" if prov.get("dirty") else "") + ":", "",
                  "```bash", *prov["commands"], "```"]
    return lines


def _reason_kind(reason: str) -> str:
    """A short name for an exclusion reason (the reasons of softgrasp.envs.rig.oracle and
    oracle_labels)."""
    r = str(reason).lower()
    for needle, kind in (("probe", "probe failure"), ("oracle failed", "oracle error"),
                         ("diverged", "simulation diverged"),
                         ("crush", "crushed before any force lifted it"),
                         ("no force up to", "not lifted up to the oracle's cap"),
                         ("no travel up to", "not lifted up to the oracle's cap")):
        if needle in r:
            return kind
    return "infeasible"


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def probe_markdown(results: dict[str, Any]) -> list[str]:
    pr = results["probe"]
    hull = results.get("outside_table_hull_rate")
    return [f"Probe over {pr['n']} probed objects: |D error| median"
            f" {_pct(pr['median_abs_d_error'])}, 90th percentile {_pct(pr['p90_abs_d_error'])},"
            f" maximum {_pct(pr['max_abs_d_error'])}; above 10%:"
            f" {_pct(pr['share_abs_d_error_above_10pct'])} of objects, above 50%:"
            f" {_pct(pr['share_abs_d_error_above_50pct'])}."
            + ("" if hull is None else f" Test queries outside the table's hull: {_pct(hull)}.")
            + "".join(f" No true D for {e.get('shape', '')} `{e.get('object', '?')}`:"
                      f" {e.get('reason', 'unknown')}." for e in pr.get("no_truth") or [])]


def atypical_markdown(checks: Sequence[figures.ProbeCheck]) -> list[str]:
    """The scored objects whose probe is not typical (and so not drawn in Fig. 5)."""
    bad = [c for c in checks if c.why is not None]
    if not bad:
        return [f"Every scored object's probe is typical (fit sound, |D error| ≤"
                f" {100 * figures.TYPICAL_D_ERROR:.0f}%)."]
    return [f"Atypical probes, {len(bad)} of {len(checks)} scored objects (not drawn on the"
            " left; crosses on the right):", "",
            "| object | shape | measured D (N/m) | true D (N/m) | D error | R² | why |",
            "|---|---|---|---|---|---|---|",
            *[f"| `{c.object}` | {c.shape} | {c.measured_d:.0f} | {_num(c.true_d)} |"
              f" {_pct(c.d_error)} | {_num(c.r_squared, '.3f')} | {_cell(c.why)} |"
              for c in bad]]


def glossary_markdown(results: dict[str, Any]) -> list[str]:
    base = results.get("baselines") or {}
    mu = base.get("nominal_friction")
    ratio = base.get("weight_ratio_f_over_w")
    fill = {"scoring": results.get("table_recursive_scoring", "prequential"),
            "mu": f" (here {mu:g})" if mu is not None else "",
            "ratio": f" (here {ratio:.3g})" if ratio is not None else "",
            "level": "" if (at := nominal_level_pct(results)) is None else f" (here {at:g}%)"}
    lines = ["Methods (each turns the probe observation into a squeeze force per palm,"
             " clipped to the action space):", ""]
    if results.get("control_mode") == "displacement":
        lines = ["Methods (displacement control: each turns the probe observation into each"
                 " palm's travel, clipped to the action space; a force rule's F becomes"
                 f" x = c F / D, c = {base.get('travel_factor', float('nan')):.3g} fitted on"
                 " the training labels with the table's margin; weight_ratio uses the median"
                 " x*/W; excess is the steady squeeze force over F*, the steady force of the"
                 " smallest lifting travel x*):", ""]
    lines += [f"- **{m}**: {METHOD_GLOSSARY[m].format(**fill)}{final_alpha_note(results, m)}"
              for m in method_order({"methods": METHOD_GLOSSARY})]
    lines += ["", "Metrics and terms:", ""]
    lines += [f"- **{k}**: {v}" for k, v in METRIC_GLOSSARY.items()]
    return lines


def _num(v: float, fmt: str = ".0f") -> str:
    return "–" if v is None or not math.isfinite(v) else format(v, fmt)


def _pct(v: float | None) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.1f}%"


def methods_table_markdown(results: dict[str, Any], timing: bool = True) -> str:
    """The methods table of report.md and of the README (generated, never typed).

    ``timing=False`` leaves out the decision time, the one column a rerun cannot repeat.
    """
    rows = ["| method | success | 95% interval | median excess | p90 excess | max excess |"
            " slip | drop | crush | shake held, vertical (median, p10) |"
            " shake held, horizontal (median, p10) | held strain (median, max) |"
            + (" decision |" if timing else ""),
            "|---|---|---|---|---|---|---|---|---|---|---|---|" + ("---|" if timing else "")]
    for m in method_order(results):
        r = results["methods"][m]
        lo, hi = r["success_ci95"]
        rows.append(f"| {m} | {_pct(r['success_rate'])} | {_pct(lo)}–{_pct(hi)} |"
                    f" {_pct(r['median_excess_force'])} | {_pct(r['p90_excess_force'])} |"
                    f" {_pct(r['max_excess_force'])} |"
                    f" {_pct(r['slip_rate'])} | {_pct(r['drop_rate'])} |"
                    f" {_pct(r['crush_rate'])} | {_shake(r)} | {_shake(r, 'lateral_')} |"
                    f" {_strain(r)} |"
                    + (f" {1e3 * r['decision_time_s']:.2f} ms |" if timing else ""))
    return "\n".join(rows)


def _shake(r: dict[str, Any], axis: str = "") -> str:
    a, lo = r.get(f"median_{axis}accel_held_m_s2"), r.get(f"p10_{axis}accel_held_m_s2")
    return "–" if a is None else f"{a:.1f}, {lo:.1f} m/s²"


def _strain(r: dict[str, Any]) -> str:
    a, hi = r.get("median_held_strain"), r.get("max_held_strain")
    return "–" if a is None else f"{_pct(a)}, {_pct(hi)}"


def print_summary(results: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    c = results["counts"]
    t = Table(title=f"{c['scored']} of {c['requested']} test objects from {results['objects']}"
                    f" scored ({c['requested'] - c['scored']} not: see report.md)",
              caption="excess: F/F* - 1 over successes; 95% CI: Wilson (report.md's glossary)")
    for col in ("method", "success", "95% CI", "median excess", "p90 excess", "slip", "drop",
                "crush", "decision ms"):
        t.add_column(col, justify="right" if col != "method" else "left",
                     no_wrap=col == "method")  # a method's name is what the row is looked up by
    for m in method_order(results):
        r = results["methods"][m]
        lo, hi = r["success_ci95"]
        t.add_row(m, _pct(r["success_rate"]), f"{_pct(lo)}–{_pct(hi)}",
                  _pct(r["median_excess_force"]), _pct(r["p90_excess_force"]),
                  _pct(r["slip_rate"]), _pct(r["drop_rate"]), _pct(r["crush_rate"]),
                  f"{1e3 * r['decision_time_s']:.2f}")
    Console(width=max(Console().width, 120)).print(t)
