"""What evaluate.py writes: results.json (its schema), per_object.csv, and the counts.

Every requested test object is counted: it is either scored (feasible: some force lifted
it without crushing it) or excluded with its reason, and per_object.csv has one row for
each requested object with the evidence.
"""

from __future__ import annotations

import csv
import io
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from softgrasp.envs.labels.oracle_labels import OracleLabel
from softgrasp.envs.model.families import RefusedObject
from softgrasp.envs.rig.shake import ShakeResult
from softgrasp.envs.rig.trial import GraspOutcome
from softgrasp.envs.util.files import atomic_write_text

SCHEMA_VERSION = 7
"""4: the horizontal shake (``*_lateral_accel_held_m_s2``). 5: a diverged shake is its own
result (``shake_diverged_rate``; its accelerations are left out of the shake medians).
6: ``counts.refused``, the objects-file entries that are no usable object (each excluded
with its reason, its ``object`` the entry's place, e.g. ``objects[3]``). 7: the calibrated
learners (``calibration``, the ``*_calibrated`` and ``*_online`` methods)."""
# |D error| thresholds whose exceedance shares results.json reports (the tail, not only p90).
D_ERROR_THRESHOLDS = (0.10, 0.50)

METHOD_FIELDS = ("n", "success_rate", "success_ci95", "median_excess_force",
                 "p90_excess_force", "max_excess_force", "slip_rate", "drop_rate",
                 "crush_rate", "diverged_rate", "decision_time_s", "median_accel_held_m_s2",
                 "p10_accel_held_m_s2", "median_lateral_accel_held_m_s2",
                 "p10_lateral_accel_held_m_s2", "median_held_strain", "max_held_strain",
                 "median_strain_energy_j", "shake_diverged_rate")
"""Keys of each ``methods[NAME]`` entry (a file of schema 4 or older has no
``shake_diverged_rate``)."""

RESULTS_SCHEMA: dict[str, str] = {
    "schema_version": f"int ({SCHEMA_VERSION})",
    "run": "str: the run directory, relative to the working directory",
    "objects": "str: the test family or objects file",
    "backend": "str: the physics backend of the probes and trials (evaluate.py --backend)",
    "trained_backend": "str: the backend the run was trained on (its labels and table)",
    "control_mode": "str: force or displacement (commands in N or in m of palm travel)",
    "sb3_trained_on": "str | null",
    "counts": "{requested, scored, infeasible, probe_failed, refused: int, excluded: [{object,"
              " shape, reason}]}",
    "methods": "{NAME: {" + ", ".join(METHOD_FIELDS) + "}}",
    "methods_skipped": "{NAME: reason}",
    "probe": "{n, median_abs_d_error, p90_abs_d_error, max_abs_d_error,"
             " share_abs_d_error_above_10pct, share_abs_d_error_above_50pct,"
             " no_truth: [{object, shape, reason}], friction: {n, median_abs_error,"
             " p90_abs_error, max_abs_error, share_abs_error_above_10pct} | null}",
    "table_recursive_scoring": "str: how table_recursive (and each *_online row) was scored",
    "calibration": "{alpha, settings, rows: {LEARNER: [calibrated row, online row]},"
                   " learners: {LEARNER: {calibration_set, method, n, location,"
                   " sigma_weights, crush_side, crush_labels, cv_success, cv_median_excess,"
                   " cv, rate, rate_streams, rate_chosen_on, window_too_narrow,"
                   " online_final_alpha, online_final_crush_alpha}}, reliability: {levels,"
                   " learners: {LEARNER: {n, success_rate, median_excess_force, crush_rate}}}}"
                   " | null (evaluate.calibrated off, or too few training labels)",
    "refinement_curve": "[{round, ...the method fields...}]",
    "baselines": "{nominal_friction, weight_ratio_f_over_w | weight_ratio_x_over_w and"
                 " travel_factor (displacement)}",
    "outside_table_hull_rate": "float",
    "provenance": "{commands: [train, evaluate], commit, train_commit: str | null,"
                  " dirty: bool}",
    "wall_time_s": "float",
}
"""Top-level keys of results.json and what each holds (docs/results.md's schema is made from it)."""


def schema_markdown() -> str:
    """The schema as docs/results.md shows it."""
    lines = ["```text", "{"]
    lines += [f'  "{k}": {v},' for k, v in RESULTS_SCHEMA.items()]
    lines[-1] = lines[-1].rstrip(",")
    return "\n".join([*lines, "}", "```"])


def object_counts(labels: Sequence[OracleLabel],
                  refused: Sequence[RefusedObject] = ()) -> dict[str, Any]:
    """How many objects were requested, scored, and left out, with each one's reason;
    ``refused``: the objects-file entries that are no usable object (never labelled)."""
    excluded = [{"object": r.name, "shape": r.shape, "reason": r.reason} for r in refused]
    excluded += [{"object": lab.spec.content_hash(), "shape": lab.spec.shape,
                  "reason": lab.infeasible_reason or "infeasible"}
                 for lab in labels if not lab.feasible]
    return {
        "requested": len(labels) + len(refused),
        "scored": sum(lab.feasible for lab in labels),
        "infeasible": sum((not lab.feasible) and lab.probe_ok for lab in labels),
        "probe_failed": sum(not lab.probe_ok for lab in labels),
        "refused": len(refused),
        "excluded": excluded,
    }


def probe_error_summary(measured: Sequence[float], truth: Sequence[float]) -> dict[str, Any]:
    """|D/D_true - 1| over the probed objects: median, p90, the maximum and tail shares."""
    err = np.abs(np.asarray(measured, dtype=float) / np.asarray(truth, dtype=float) - 1.0)
    out: dict[str, Any] = {"n": int(len(err))}
    if len(err) == 0:
        return {**out, "median_abs_d_error": None, "p90_abs_d_error": None,
                "max_abs_d_error": None,
                **{_share_key(t): None for t in D_ERROR_THRESHOLDS}}
    out.update(median_abs_d_error=float(np.median(err)),
               p90_abs_d_error=float(np.percentile(err, 90)),
               max_abs_d_error=float(np.max(err)))
    for t in D_ERROR_THRESHOLDS:
        out[_share_key(t)] = float(np.mean(err > t))
    return out


def friction_error_summary(measured: Sequence[float], truth: Sequence[float]
                           ) -> dict[str, Any] | None:
    """|mu_hat/mu - 1| of the slip probe over the probed objects (None: no friction probe)."""
    if len(measured) == 0:
        return None
    err = np.abs(np.asarray(measured, dtype=float) / np.asarray(truth, dtype=float) - 1.0)
    return {"n": int(len(err)), "median_abs_error": float(np.median(err)),
            "p90_abs_error": float(np.percentile(err, 90)),
            "max_abs_error": float(np.max(err)),
            "share_abs_error_above_10pct": float(np.mean(err > 0.10))}


def _share_key(threshold: float) -> str:
    return f"share_abs_d_error_above_{round(100 * threshold)}pct"


def evidence(lab: OracleLabel) -> str:
    """The oracle's trials in one cell: counts by outcome, and the decisive forces."""
    if not lab.probe_ok:
        return str(lab.probe.get("error", "probe failed")) if lab.probe else "probe failed"
    counts = Counter(o for _, o in lab.trial_outcomes)
    wins = [f for f, o in lab.trial_outcomes if o == "success"]
    crushes = [f for f, o in lab.trial_outcomes if o == "crushed"]
    parts = [f"{n} {o}" for o, n in sorted(counts.items())]
    if wins:
        parts.append(f"lowest success {min(wins):.3f} N")
    if crushes:
        parts.append(f"lowest crush {min(crushes):.3f} N")
    return "; ".join(parts)


_METHOD_COLUMNS = ("command", "outcome", "steady_force_n", "held_strain", "accel_held_m_s2",
                   "lateral_accel_held_m_s2", "strain_energy_j", "shake_diverged")
"""per_object.csv's columns for each method, each prefixed with the method's name."""


def _ladders_diverged(shake: ShakeResult) -> str:
    """Which shake ladders diverged: "vertical", "lateral", both joined by "+", or ""."""
    return "+".join(name for name, hit in (("vertical", shake.vertical_diverged),
                                           ("lateral", shake.lateral_diverged)) if hit)


_MATERIAL_COLUMNS = ("youngs_modulus_pa", "poisson_ratio", "target_deformability_n_per_m",
                     "retardation_time_s", "target_damping_n_s_per_m")


def _blank(value: float | None) -> float | str:
    return "" if value is None else value


def write_per_object(path: Path, labels: Sequence[OracleLabel], d_true: Sequence[float],
                     methods: Sequence[str], outcomes: Mapping[str, Sequence[GraspOutcome]],
                     outside: Sequence[bool],
                     shakes: Mapping[str, Sequence[ShakeResult]] | None = None,
                     friction_index: int | None = None,
                     refused: Sequence[RefusedObject] = ()) -> None:
    """One row per requested object; method columns are empty for excluded objects.

    ``outcomes[m]``, ``shakes[m]`` and ``outside`` list the scored (feasible) objects in
    ``labels`` order; a method without a shake test leaves its shake columns empty.
    ``refused`` entries come first, each with what its file gave and why it is no object.
    """
    shakes = shakes or {}
    cols = ["object", "shape", "mass_kg", "spring_stiffness_n_per_m",
            "spring_damping_n_s_per_m", "friction", "scored", "reason", "evidence",
            "weight_n", "measured_d_n_per_m", "true_d_n_per_m", "oracle_force_n",
            "crush_force_n", "measured_friction", "outside_hull"]
    # The material fields get columns where an object uses them (paper-mode files keep theirs).
    extra = [f for f in _MATERIAL_COLUMNS
             if any(getattr(lab.spec, f) is not None for lab in labels)]
    cols[5:5] = extra
    for m in methods:
        cols += [f"{m}_{c}" for c in _METHOD_COLUMNS]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(cols)
    for r in refused:
        given = r.entry if isinstance(r.entry, Mapping) else {}
        row = [r.name, r.shape, *[given.get(c, "") for c in cols[2:6]], False, r.reason]
        w.writerow(row + [""] * (len(cols) - len(row)))
    k = 0
    for i, lab in enumerate(labels):
        s = lab.spec
        row = [s.content_hash(), s.shape, s.mass_kg, _blank(s.spring_stiffness_n_per_m),
               s.spring_damping_n_s_per_m, *(_blank(getattr(s, f)) for f in extra),
               s.friction, lab.feasible,
               lab.infeasible_reason or "", evidence(lab),
               float(lab.observation[0]) if lab.probe_ok else "",
               float(lab.observation[1]) if lab.probe_ok else "",
               d_true[i] if math.isfinite(d_true[i]) else "",
               lab.force_n if lab.feasible else "",
               lab.crush_force_n if math.isfinite(lab.crush_force_n) else "",
               float(lab.observation[friction_index])
               if friction_index is not None and lab.probe_ok else ""]
        if lab.feasible:
            row.append(outside[k])
            for m in methods:
                o = outcomes[m][k]
                sh = shakes[m][k] if m in shakes else None
                row += [o.command, o.outcome, o.steady_force_n, o.held_strain,
                        "" if sh is None else sh.accel_held_m_s2,
                        "" if sh is None or not math.isfinite(sh.lateral_accel_held_m_s2)
                        else sh.lateral_accel_held_m_s2,
                        "" if sh is None or not math.isfinite(sh.strain_energy_j)
                        else sh.strain_energy_j,
                        "" if sh is None else _ladders_diverged(sh)]
            k += 1
        else:
            row += [""] * (1 + len(_METHOD_COLUMNS) * len(methods))
        w.writerow(row)
    atomic_write_text(path, buf.getvalue())
