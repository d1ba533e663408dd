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

from agents.learning_table import LearningTable
from envs.objects import ObjectSpec
from envs.oracle import coulomb_force_n
from envs.oracle_labels import OracleLabel
from envs.parallel import map_jobs
from envs.rig import RigSetup
from envs.trial import GraspOutcome, TrialSettings

Z_95 = 1.959963984540054  # two-sided 95% normal quantile
METHODS = ("table_nearest", "table_interpolated", "table_recursive", "sb3",
           "coulomb_baseline", "max_force")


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


def coulomb_command_n(weight_n: float, trial: TrialSettings, nominal_friction: float) -> float:
    """The Coulomb baseline: the rigid two-palm estimate from the measured weight and an
    assumed friction, W (1 + a_max / g) / (2 mu_nominal)."""
    return coulomb_force_n(nominal_friction, weight_n=weight_n,
                           accel_m_s2=trial.lift_peak_accel_m_s2())


@dataclass(frozen=True)
class TrialJob:
    """One object and the commands (N) to try on it; picklable for worker processes."""

    spec: ObjectSpec
    commands_n: tuple[float, ...]
    rig: RigSetup


def run_trial_job(job: TrialJob) -> list[GraspOutcome]:
    """Try every command of ``job`` on its object: one batched pass where the backend can."""
    return job.rig.grasp_trials(job.spec, job.commands_n, "force")


def run_trials(jobs: Sequence[TrialJob], workers: int = 1, progress: bool = True,
               desc: str = "grasp trials") -> list[list[GraspOutcome]]:
    return map_jobs(run_trial_job, jobs, workers, progress, desc)


def score(outcomes: Sequence[GraspOutcome], oracle_n: Sequence[float],
          decision_time_s: Sequence[float]) -> dict[str, Any]:
    """The per-method summary of ``results.json`` (excess as a fraction of F*)."""
    n = len(outcomes)
    wins = [o for o in outcomes if o.success]
    excess = np.array([o.command / f - 1.0 for o, f in zip(outcomes, oracle_n, strict=True)
                       if o.success and math.isfinite(f) and f > 0])
    lo, hi = wilson_interval(len(wins), n)
    return {
        "n": n,
        "success_rate": len(wins) / n if n else 0.0,
        "success_ci95": [lo, hi],
        "median_excess_force": float(np.median(excess)) if len(excess) else None,
        "p90_excess_force": float(np.percentile(excess, 90)) if len(excess) else None,
        "slip_rate": sum(o.slipped for o in outcomes) / n if n else 0.0,
        "drop_rate": sum(o.dropped for o in outcomes) / n if n else 0.0,
        "crush_rate": sum(o.crushed for o in outcomes) / n if n else 0.0,
        "decision_time_s": float(np.median(decision_time_s)) if len(decision_time_s) else 0.0,
    }


def recursive_refinement(
    table: LearningTable,
    labels: Sequence[OracleLabel],
    rig: RigSetup,
    rounds: int,
    progress: bool = True,
) -> tuple[list[GraspOutcome], list[float], list[dict[str, Any]]]:
    """Use the table on the test stream ``rounds`` times, refining it after every grasp.

    Returns the last round's outcomes and decision times, and one summary per round (round
    0 is the table as built, scored on the same stream before any update).
    """
    from tqdm.auto import tqdm

    curve = []
    outcomes: list[GraspOutcome] = []
    times: list[float] = []
    oracle = [lab.force_n for lab in labels]
    bar = tqdm(total=rounds * len(labels), desc="recursive refinement", disable=not progress)
    try:
        for r in range(rounds + 1):
            outcomes, times = [], []
            for lab in labels:
                t0 = time.perf_counter()
                cmd = table.retrieve(lab.observation).force_n
                times.append(time.perf_counter() - t0)
                (res,) = rig.grasp_trials(lab.spec, (cmd,))
                outcomes.append(res)
                if r < rounds:
                    table.update(lab.observation, cmd, res.outcome, res.palm_travel_m)
                    bar.update()
            curve.append({"round": r, **score(outcomes, oracle, times)})
    finally:
        bar.close()
    return outcomes, times, curve


def decide(method: Callable[[np.ndarray], float], labels: Sequence[OracleLabel]
           ) -> tuple[list[float], list[float]]:
    """Each label's command from ``method`` and the wall time each decision took."""
    cmds, times = [], []
    for lab in labels:
        t0 = time.perf_counter()
        cmds.append(float(method(lab.observation)))
        times.append(time.perf_counter() - t0)
    return cmds, times
