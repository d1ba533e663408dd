"""The paper's iterative lifting, phase I(c): the minimum grasp force F* of a known object.

"Determine force necessary to grasp known object by iteratively lifting object": the
oracle that labels training data and scores every method. Written against
``GraspBackend``; results are cached by ``envs.oracle_labels`` (the one label cache).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from envs.lattice import Lattice
from envs.objects import ObjectSpec
from envs.physics.base import GRAVITY_M_S2, GraspBackend, SimulationDiverged
from envs.trial import GraspOutcome, TrialSettings, grasp_trial
from envs.validation import FRACTION, POSITIVE, Bounds, validate_fields


@dataclass(frozen=True)
class OracleSettings:
    """How :func:`min_grasp_force` brackets and bisects."""

    start_fraction: float = 0.6
    """First force as a fraction of the Coulomb estimate m(g + a_max)/(2 mu)."""
    growth: float = 1.3
    """Geometric growth of the force until a trial succeeds."""
    max_force_n: float = 100.0
    """Give up (infeasible) when no force up to this lifts the object."""
    tol: float = 0.02
    """Relative bracket width at which bisection stops."""

    def __post_init__(self) -> None:
        validate_fields(self, {"start_fraction": POSITIVE, "max_force_n": POSITIVE,
                               "growth": Bounds(1.0, math.inf, False, False), "tol": FRACTION})


@dataclass(frozen=True)
class OracleResult:
    """The minimum grasp force F* and the trials that found it."""

    force_n: float
    """Smallest force that lifted the object (the bracket's upper end); inf if infeasible."""
    palm_travel_m: float
    """Palm travel at ``force_n``."""
    feasible: bool
    monotone: bool
    """False when some failure lay above some success (outcomes not monotone in force)."""
    lower_force_n: float
    """Largest force that failed below ``force_n`` (the bracket's lower end)."""
    trials: list[GraspOutcome] = field(default_factory=list)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["trials"] = [asdict(t) for t in self.trials]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> OracleResult:
        return cls(**{**d, "trials": [GraspOutcome(**t) for t in d["trials"]]})


def coulomb_force_n(
    friction: float,
    *,
    mass_kg: float | None = None,
    weight_n: float | None = None,
    accel_m_s2: float = 0.0,
    gravity_m_s2: float = GRAVITY_M_S2,
) -> float:
    """Rigid two-palm Coulomb estimate of the squeeze force: each palm's friction carries
    half the load, m(g + a) from a known mass or W(1 + a/g) from the scale's weight."""
    if (mass_kg is None) == (weight_n is None):
        raise ValueError("coulomb_force_n needs exactly one of mass_kg and weight_n")
    if mass_kg is not None:
        load_n = mass_kg * (gravity_m_s2 + accel_m_s2)
    else:
        load_n = weight_n * (1.0 + accel_m_s2 / gravity_m_s2)
    return load_n / (2.0 * friction)


def _run_batch(backend: GraspBackend, spec: ObjectSpec, forces: list[float],
               trial: TrialSettings, lattice: Lattice | None) -> list[GraspOutcome]:
    """Try ``forces`` in passes of ``batch_size``; a diverged pass counts as crushing."""
    out: list[GraspOutcome] = []
    b = backend.batch_size
    for start in range(0, len(forces), b):
        chunk = forces[start : start + b]
        padded = chunk + [chunk[-1]] * (b - len(chunk))
        try:
            res = grasp_trial(backend, spec, np.asarray(padded), "force", trial, lattice)
        except SimulationDiverged:
            res = [GraspOutcome("crushed", f, "force", math.nan, math.nan, 0.0, math.inf,
                                0.0, 0.0) for f in padded]
        out.extend(res[: len(chunk)])
    return out


def min_grasp_force(
    backend: GraspBackend,
    spec: ObjectSpec,
    tol: float | None = None,
    trial: TrialSettings | None = None,
    settings: OracleSettings | None = None,
    lattice: Lattice | None = None,
) -> OracleResult:
    """The paper's iterative lifting: the smallest squeeze force that lifts ``spec``.

    Raise the force geometrically from ``start_fraction`` of the Coulomb estimate until a
    trial succeeds, then narrow [last failure, first success] until its relative width is
    below ``tol``. A batched backend tries ``batch_size`` forces per pass: geometric steps
    at once, then ``batch_size`` evenly spaced interior points per pass (multisection).
    """
    trial = trial or TrialSettings()
    cfg = settings or OracleSettings()
    if tol is not None:
        cfg = replace(cfg, tol=tol)
    b = backend.batch_size
    force = cfg.start_fraction * coulomb_force_n(
        spec.friction, mass_kg=spec.mass_kg, accel_m_s2=trial.lift_peak_accel_m_s2())
    trials: list[GraspOutcome] = []
    lo, hi = 0.0, math.inf
    while math.isinf(hi) and force <= cfg.max_force_n:
        forces = [min(force * cfg.growth**i, cfg.max_force_n) for i in range(b)]
        forces = sorted(set(forces))
        results = _run_batch(backend, spec, forces, trial, lattice)
        trials += results
        wins = [r.command for r in results if r.success]
        if wins:
            hi = min(wins)
            below = [r.command for r in results if r.command < hi]
            lo = max(below) if below else lo
        else:
            lo = max(forces)
            if any(r.crushed for r in results) or lo >= cfg.max_force_n:
                break
            force = forces[-1] * cfg.growth
    if math.isinf(hi):
        return OracleResult(math.inf, math.nan, False, True, lo, trials)
    if lo == 0.0:  # the very first force lifted: find a failure below it
        lo = hi
        while lo > 0:
            lo /= cfg.growth
            results = _run_batch(backend, spec, [lo], trial, lattice)
            trials += results
            if not results[0].success:
                break
            hi = lo
    while (hi - lo) / hi > cfg.tol:
        forces = [lo + (hi - lo) * (i + 1) / (b + 1) for i in range(b)]
        results = _run_batch(backend, spec, forces, trial, lattice)
        trials += results
        wins = [r.command for r in results if r.success]
        new_hi = min(wins) if wins else hi
        fails = [r.command for r in results if not r.success and r.command < new_hi]
        lo, hi = (max(fails) if fails else lo), new_hi
    best = min((t for t in trials if t.success and t.command == hi), key=lambda t: t.command)
    monotone = not any(
        (not t.success) and t.command > s.command for t in trials for s in trials if s.success
    )
    return OracleResult(hi, best.palm_travel_m, True, monotone, lo, trials)
