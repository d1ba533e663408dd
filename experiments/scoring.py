"""Scoring grasp commands against the oracle on test objects: trials, rates, intervals.

A method is anything that turns a probe observation into a squeeze force. Each test object
gets every method's command tried in a real grasp trial (one batched pass per object on
the particle backend), and each method is scored by its success rate (with a Wilson 95%
interval), its excess force F/F* - 1 over successes, and its slip, drop and crush rates.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from softgrasp.agents.learning_table import LearningTable
from softgrasp.envs.labels.executors import LOCAL, ExecutorSettings
from softgrasp.envs.labels.oracle_labels import OracleLabel
from softgrasp.envs.labels.parallel import map_jobs
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.rig.setup import RigSetup
from softgrasp.envs.rig.shake import ShakeResult
from softgrasp.envs.rig.trial import GraspOutcome

Z_95 = 1.959963984540054  # two-sided 95% normal quantile
# A lost worker's error text kept in a trial's error (Ray's tracebacks run long).
_REASON_CHARS = 300
METHODS = ("table_nearest", "table_interpolated", "table_recursive", "table_calibrated",
           "table_online", "sb3", "sb3_warm_start", "sb3_calibrated", "sb3_online",
           "sb3_warm_start_calibrated", "sb3_warm_start_online",
           "supervised", "supervised_calibrated", "supervised_online",
           "coulomb_baseline", "coulomb_probed", "weight_ratio", "fos_baseline", "max_force")


CALIBRATED_ROWS: dict[str, tuple[str, str]] = {
    "table_interpolated": ("table_calibrated", "table_online"),
    "sb3": ("sb3_calibrated", "sb3_online"),
    "sb3_warm_start": ("sb3_warm_start_calibrated", "sb3_warm_start_online"),
    "supervised": ("supervised_calibrated", "supervised_online"),
}
"""Base learner -> its offline-calibrated row (the conformal margin at 1 - α) and its online
row (adaptive conformal inference on the test stream): softgrasp.experiments.calibrated."""


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (sensible at 0% and 100% too)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return (lo, hi)


@dataclass(frozen=True)
class TrialJob:
    """One object and the commands (N) to try on it; picklable for worker processes."""

    spec: ObjectSpec
    commands_n: tuple[float, ...]
    """Forces (N), or palm travels (m) in displacement control."""
    rig: RigSetup
    control_mode: str = "force"


def run_trial_job(job: TrialJob) -> tuple[list[GraspOutcome], list[ShakeResult]]:
    """Try every command of ``job`` on its object, each followed by the shake test: one
    batched pass where the backend can."""
    return job.rig.shake_trials(job.spec, job.commands_n, job.control_mode)


Pass = tuple[ObjectSpec, tuple[float, ...], str]
"""One object's commands and their control mode."""


def _trial_pass(rig: RigSetup, job: Pass) -> tuple[list[GraspOutcome], list[ShakeResult]]:
    return rig.shake_trials(job[0], job[1], job[2])


def _lost_pass(job: Pass, exc: BaseException) -> tuple[list[GraspOutcome], list[ShakeResult]]:
    """A pass whose worker failed for good (Ray): each of its trials counts as diverged
    (it gave no outcome), with the reason, rather than stopping the evaluation."""
    why = f"the worker failed: {type(exc).__name__}: {str(exc).strip()[:_REASON_CHARS]}"
    return ([GraspOutcome("diverged", float(c), job[2], math.nan, math.nan, 0.0, math.nan,
                          0.0, 0.0, math.nan, error=why) for c in job[1]],
            [ShakeResult(0.0, math.nan, 0.0) for _ in job[1]])


def run_trials(jobs: Sequence[TrialJob], workers: int = 1, progress: bool = True,
               desc: str = "grasp trials", executor: ExecutorSettings = LOCAL
               ) -> list[tuple[list[GraspOutcome], list[ShakeResult]]]:
    """Every job's trials on ``executor``, in job order. Jobs that share one rig (as
    evaluate.py's do) send it once (Ray: through the object store), each task only its
    objects and commands."""
    if not jobs:
        return []
    if any(job.rig != jobs[0].rig for job in jobs[1:]):
        return map_jobs(run_trial_job, jobs, workers, progress, desc, executor=executor)
    return map_jobs(_trial_pass, [(job.spec, job.commands_n, job.control_mode)
                                  for job in jobs], workers,
                    progress, desc, executor=executor, shared=jobs[0].rig,
                    on_failure=_lost_pass)


def squeeze_force_n(outcome: GraspOutcome) -> float:
    """The force a grasp squeezed with: its command in force control, its steady palm force
    in displacement control (the command is a travel there)."""
    if outcome.control_mode == "displacement":
        return float(outcome.steady_force_n)
    return float(outcome.command)


def score(outcomes: Sequence[GraspOutcome], oracle_n: Sequence[float],
          decision_time_s: Sequence[float], shakes: Sequence[ShakeResult] | None = None
          ) -> dict[str, Any]:
    """The per-method summary of ``results.json`` (excess as a fraction of F*); with the
    shake test's results, the acceleration held and the damage proxy over successes."""
    n = len(outcomes)
    wins = [o for o in outcomes if o.success]
    excess = np.array([squeeze_force_n(o) / f - 1.0
                       for o, f in zip(outcomes, oracle_n, strict=True)
                       if o.success and math.isfinite(f) and f > 0])
    lo, hi = wilson_interval(len(wins), n)
    return {
        "n": n,
        "success_rate": len(wins) / n if n else 0.0,
        "success_ci95": [lo, hi],
        "median_excess_force": float(np.median(excess)) if len(excess) else None,
        "p90_excess_force": float(np.percentile(excess, 90)) if len(excess) else None,
        "max_excess_force": float(np.max(excess)) if len(excess) else None,
        "slip_rate": sum(o.slipped for o in outcomes) / n if n else 0.0,
        "drop_rate": sum(o.dropped for o in outcomes) / n if n else 0.0,
        "crush_rate": sum(o.crushed for o in outcomes) / n if n else 0.0,
        "diverged_rate": sum(o.diverged for o in outcomes) / n if n else 0.0,
        "decision_time_s": float(np.median(decision_time_s)) if len(decision_time_s) else 0.0,
        **_damage(outcomes, shakes),
    }


def _damage(outcomes: Sequence[GraspOutcome], shakes: Sequence[ShakeResult] | None
            ) -> dict[str, float | None]:
    """Shake and damage fields over the successful grasps (None: none, or no shake test).

    A ladder that diverged measured where the simulation gave out, not where the grip did,
    so its acceleration is left out of that ladder's median and p10 and counted instead in
    ``shake_diverged_rate``, the share of successful grasps whose shake diverged."""
    keys = ("median_accel_held_m_s2", "p10_accel_held_m_s2", "median_lateral_accel_held_m_s2",
            "p10_lateral_accel_held_m_s2", "median_held_strain", "max_held_strain",
            "median_strain_energy_j", "shake_diverged_rate")
    won = [i for i, o in enumerate(outcomes) if o.success]
    if shakes is None or not won:
        return dict.fromkeys(keys)
    accel = _held_levels([shakes[i] for i in won], "accel_held_m_s2", "vertical_diverged")
    strain = np.array([outcomes[i].held_strain for i in won])
    energy = np.array([shakes[i].strain_energy_j for i in won])
    finite = energy[np.isfinite(energy)]
    lateral = _held_levels([shakes[i] for i in won], "lateral_accel_held_m_s2",
                           "lateral_diverged")
    return dict(zip(keys, (_quantile(accel, 50), _quantile(accel, 10),
                           _quantile(lateral, 50), _quantile(lateral, 10),
                           float(np.median(strain)), float(np.max(strain)),
                           float(np.median(finite)) if len(finite) else None,
                           sum(shakes[i].diverged for i in won) / len(won)), strict=True))


def _held_levels(shakes: Sequence[ShakeResult], field: str, diverged: str) -> np.ndarray:
    """One ladder's accelerations held, less the ladders that diverged and the NaNs of a
    backend that does not carry."""
    a = np.array([getattr(s, field) for s in shakes if not getattr(s, diverged)], dtype=float)
    return a[np.isfinite(a)]


def _quantile(values: np.ndarray, percent: float) -> float | None:
    return float(np.percentile(values, percent)) if len(values) else None


PREQUENTIAL = ("prequential: each test object is scored with the table as it stood before"
               " that object's own grasp refined it (round 0 of the stream)")


def recursive_refinement(
    table: LearningTable,
    labels: Sequence[OracleLabel],
    rig: RigSetup,
    rounds: int,
    progress: bool = True,
) -> tuple[list[GraspOutcome], list[float], list[dict[str, Any]]]:
    """Use the table on the test stream, refining it after every grasp, ``rounds`` + 1 times.

    Returns round 0's outcomes and decision times: each object was grasped with the table as
    it stood before that object's own grasp updated it (prequential, :data:`PREQUENTIAL`).
    The curve has one summary per pass; passes 1 and later revisit objects the table has
    already learned from, so they measure test-time adaptation, not generalisation.
    """
    from tqdm.auto import tqdm

    curve = []
    first: tuple[list[GraspOutcome], list[float]] = ([], [])
    oracle = [lab.force_n for lab in labels]
    bar = tqdm(total=(rounds + 1) * len(labels), desc="recursive refinement",
               disable=not progress)
    try:
        for r in range(rounds + 1):
            outcomes, times = [], []
            for lab in labels:
                t0 = time.perf_counter()
                cmd = table.retrieve(lab.observation).force_n
                times.append(time.perf_counter() - t0)
                (res,) = rig.grasp_trials(lab.spec, (cmd,))
                outcomes.append(res)
                table.update(lab.observation, cmd, res.outcome, res.palm_travel_m)
                bar.update()
            if r == 0:
                first = (outcomes, times)
            curve.append({"round": r, **score(outcomes, oracle, times)})
    finally:
        bar.close()
    return first[0], first[1], curve


def decide(method: Callable[[np.ndarray], float], labels: Sequence[OracleLabel]
           ) -> tuple[list[float], list[float]]:
    """Each label's command from ``method`` and the wall time each decision took."""
    cmds, times = [], []
    for lab in labels:
        t0 = time.perf_counter()
        cmds.append(float(method(lab.observation)))
        times.append(time.perf_counter() - t0)
    return cmds, times
