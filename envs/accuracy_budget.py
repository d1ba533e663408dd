"""The accuracy budget that speed work answers to (``softgrasp.envs.schedule``).

A schedule is read on a golden set of objects from every family, paper mode and material
mode alike, and compared with the reference: the exact schedule at a quarter of its step.
Per object it reads what the env observes and what the oracle labels:

| reading | how | budget |
|---|---|---|
| D | the deformability probe's fit | within 1% of the reference |
| damping c | the damping probe's fit as observed (0 where refused) | within 5% |
| F* | the oracle's search, to ``ORACLE_TOL`` (the tracks': 2%) | within 1% |
| outcome classes | trials at ``COMMAND_FACTORS`` x the Coulomb force | the same on >= 99% |

Every object of the set is counted; an object whose reading failed counts as over budget.
``benchmarks/bench_accuracy_budget.py`` prints the table; a slow test holds the fast
schedule to it (``tests/test_accuracy_budget.py``).
"""

from __future__ import annotations

import math
import multiprocessing
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from softgrasp.envs.model.families import family_sampler
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.rig.damping_probe import measure_damping
from softgrasp.envs.rig.iterative_lifting import OracleSettings, coulomb_force_n
from softgrasp.envs.rig.probes import ProbeSettings, measure_deformability
from softgrasp.envs.rig.setup import RigSetup
from softgrasp.envs.schedule import apply_schedule

GOLDEN_FAMILIES = ("train_paper", "unseen_paper", "train", "unseen", "household_train",
                   "household_unseen")
"""Every shipped family: the paper-mode draws, their material twins, the household items."""
REFERENCE_DT_FRACTION = 0.25
BUDGET = {"f_star": 0.01, "deformability": 0.01, "damping": 0.05}
"""Largest relative error allowed per reading (``OUTCOME_AGREEMENT`` for the outcomes)."""
OUTCOME_AGREEMENT = 0.99
ORACLE_TOL = 0.002
COMMAND_FACTORS = (0.5, 0.8, 0.9, 1.1, 1.3, 2.0, 4.0)
"""Trial commands, in units of the object's rigid Coulomb force W(1 + a/g) / (2 mu)."""
_ORACLE = {"start_fraction": 0.6, "growth": 1.3, "max_force_n": 30.0, "tol": ORACLE_TOL}


@dataclass(frozen=True)
class Reading:
    """What one schedule read on one object."""

    family: str
    name: str
    deformability_n_per_m: float
    damping_n_s_per_m: float
    f_star_n: float
    outcomes: tuple[str, ...]
    probe_steps: int
    wall_s: float
    damping_fit_ok: bool = False
    error: str | None = None

    @property
    def observed_damping(self) -> float:
        """The damping the env observes: the fit's c, 0 where the fit was refused."""
        return self.damping_n_s_per_m if self.damping_fit_ok else 0.0


def golden_set(per_family: int = 7, seed: int = 2026) -> list[tuple[str, ObjectSpec]]:
    """``per_family`` draws from each of :data:`GOLDEN_FAMILIES`, each family from its own
    seeded generator (so the set does not change when a family is added)."""
    out = []
    for i, family in enumerate(GOLDEN_FAMILIES):
        rng, draw = np.random.default_rng([seed, i]), family_sampler(family)
        out += [(family, draw(rng)) for _ in range(per_family)]
    return out


def env_kwargs(schedule: str, dt_fraction: float = 1.0) -> dict[str, Any]:
    """The particle env of ``schedule``, its default step scaled by ``dt_fraction``."""
    from softgrasp.envs.physics.particles.settings import ParticleSettings

    kwargs: dict[str, Any] = {"backend": "particles", "schedule": schedule}
    if dt_fraction != 1.0:
        kwargs["backend_kwargs"] = {"settings": ParticleSettings(dt_fraction=dt_fraction)}
    return kwargs


def read_object(family: str, spec: ObjectSpec, schedule: str, dt_fraction: float = 1.0,
                levers: tuple[str, ...] | None = None) -> Reading:
    """Probe ``spec``, search its F* and try it at :data:`COMMAND_FACTORS` under
    ``schedule`` (the fast one with only ``levers``, when given); a divergence or any error
    is kept in ``error``."""
    from softgrasp.envs.squeeze_lift import SqueezeLiftEnv

    wall0 = time.perf_counter()
    env = SqueezeLiftEnv(object_family=[spec], **env_kwargs(schedule, dt_fraction))
    setup, damping_settings = env.rig_setup, env.damping_settings
    if levers is not None:
        rig_schedule = apply_schedule(schedule, "particles", {}, ProbeSettings(), levers=levers)
        setup = RigSetup("particles", rig_schedule.backend_kwargs, setup.trial,
                         rig_schedule.probe, rig_schedule.probe_backend_kwargs)
        damping_settings = rig_schedule.damping
    rig = setup.make_probe_backend()
    try:
        (probe,) = measure_deformability(rig, spec, setup.probe)
        steps = round(rig.time_s / rig.dt_s)
        (damping,) = measure_damping(rig, spec, setup.probe, damping=damping_settings)
        steps += round(rig.time_s / rig.dt_s)
        oracle = setup.min_grasp_force(spec, OracleSettings(**_ORACLE))
        coulomb = coulomb_force_n(spec.friction, mass_kg=spec.mass_kg,
                                  accel_m_s2=setup.trial.lift_peak_accel_m_s2())
        trials = setup.grasp_trials(spec, [f * coulomb for f in COMMAND_FACTORS])
        return Reading(family, _name(spec), float(probe.deformability_n_per_m),
                       float(damping.damping_n_s_per_m), float(oracle.force_n),
                       tuple(t.outcome for t in trials), steps, time.perf_counter() - wall0,
                       bool(damping.fit_ok))
    except Exception as exc:  # noqa: BLE001 - an object that fails is counted, not skipped
        return Reading(family, _name(spec), math.nan, math.nan, math.nan, (), 0,
                       time.perf_counter() - wall0, error=f"{type(exc).__name__}: {exc}")
    finally:
        rig.close()
        env.close()


def _name(spec: ObjectSpec) -> str:
    return f"{spec.shape} {spec.mass_kg * 1e3:.0f} g {spec.content_hash()[:6]}"


def _read(job: tuple) -> Reading:
    return read_object(*job)


def read_all(objects: list[tuple[str, ObjectSpec]], schedule: str, dt_fraction: float = 1.0,
             workers: int = 1, levers: tuple[str, ...] | None = None) -> list[Reading]:
    """:func:`read_object` of every object, in order, on ``workers`` processes."""
    jobs = [(family, spec, schedule, dt_fraction, levers) for family, spec in objects]
    if workers <= 1:
        return [_read(j) for j in jobs]
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        return pool.map(_read, jobs, chunksize=1)


def relative_error(value: float, reference: float) -> float:
    """|value - reference| / |reference|; 0 when both are the same infinity or zero, inf
    when only one is finite or either is NaN."""
    if value == reference:
        return 0.0
    if not (math.isfinite(value) and math.isfinite(reference)) or reference == 0.0:
        return math.inf
    return abs(value - reference) / abs(reference)


def compare(readings: list[Reading], references: list[Reading]) -> dict[str, Any]:
    """Per-object errors of ``readings`` against ``references`` (same objects, same order)
    and the budget's verdict, counting every object."""
    rows, agree, trials = [], 0, 0
    for r, ref in zip(readings, references, strict=True):
        row = {"family": r.family, "name": r.name, "error": r.error or ref.error,
               "steps": r.probe_steps, "reference_steps": ref.probe_steps,
               "wall_s": r.wall_s, "reference_wall_s": ref.wall_s}
        row["f_star"] = relative_error(r.f_star_n, ref.f_star_n)
        row["deformability"] = relative_error(r.deformability_n_per_m, ref.deformability_n_per_m)
        row["damping"] = relative_error(r.observed_damping, ref.observed_damping)
        comparable = len(r.outcomes) == len(ref.outcomes)
        row["outcomes_same"] = sum(a == b for a, b in zip(r.outcomes, ref.outcomes,
                                                          strict=True)) if comparable else 0
        agree += row["outcomes_same"]
        trials += max(len(ref.outcomes), len(COMMAND_FACTORS))
        rows.append(row)
    summary = {name: _tails([row[name] for row in rows], limit)
               for name, limit in BUDGET.items()}
    summary["outcomes"] = {"same": agree, "trials": trials, "share": agree / trials,
                           "ok": agree / trials >= OUTCOME_AGREEMENT}
    summary["errors"] = sum(row["error"] is not None for row in rows)
    summary["ok"] = all(v["ok"] for v in summary.values() if isinstance(v, dict)) and (
        summary["errors"] == 0)
    return {"objects": rows, "summary": summary}


def _tails(errors: list[float], limit: float) -> dict[str, Any]:
    e = np.asarray(errors, dtype=float)
    e = np.where(np.isnan(e), np.inf, e)
    return {"median": float(np.median(e)), "p90": float(np.quantile(e, 0.9)),
            "max": float(e.max()), "over": int(np.sum(e > limit)), "n": len(e),
            "limit": limit, "ok": bool(np.all(e <= limit))}


def as_dicts(readings: list[Reading]) -> list[dict[str, Any]]:
    return [asdict(r) for r in readings]

