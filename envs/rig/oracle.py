"""The oracle: the paper's iterative lifting (``softgrasp.envs.rig.iterative_lifting``) run on
a physics backend, one trial or a batch of them per pass, optionally with a guessed next
trial on a spare backend (``softgrasp.envs.rig.oracle_speculation``). It labels training
data and scores every method; results are cached by ``softgrasp.envs.labels.oracle_labels``
(the one label cache).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from softgrasp.envs.model.lattice import Lattice
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.base import GraspBackend
from softgrasp.envs.rig import oracle_speculation
from softgrasp.envs.rig.iterative_lifting import (
    MIN_D_N_PER_M,
    MIN_FRICTION,
    OracleResult,
    OracleSettings,
    RunTrials,
    coulomb_force_n,
    iterative_lifting,
    palm_travel_m,
)
from softgrasp.envs.rig.trial import GraspOutcome, TrialSettings, grasp_trial

__all__ = [
    "MIN_D_N_PER_M",
    "MIN_FRICTION",
    "OracleResult",
    "OracleSettings",
    "RunTrials",
    "coulomb_force_n",
    "iterative_lifting",
    "min_grasp_force",
    "palm_travel_m",
]


def _run_batch(backend: GraspBackend, spec: ObjectSpec, forces: list[float],
               trial: TrialSettings, lattice: Lattice | None,
               control_mode: str = "force", early_exit: bool = True) -> list[GraspOutcome]:
    """Try ``forces`` in passes of ``batch_size``; a diverged pass is retried force by force
    (every copy the same force), so one unstable copy cannot spoil the others."""
    out: list[GraspOutcome] = []
    b = backend.batch_size
    for start in range(0, len(forces), b):
        chunk = forces[start : start + b]
        padded = chunk + [chunk[-1]] * (b - len(chunk))
        res = grasp_trial(backend, spec, np.asarray(padded), control_mode, trial, lattice,
                          early_exit)
        if b > 1 and any(r.diverged for r in res):
            res = [grasp_trial(backend, spec, f, control_mode, trial, lattice, early_exit)[0]
                   for f in chunk]
        out.extend(res[: len(chunk)])
    return out


def min_grasp_force(
    backend: GraspBackend,
    spec: ObjectSpec,
    tol: float | None = None,
    trial: TrialSettings | None = None,
    settings: OracleSettings | None = None,
    lattice: Lattice | None = None,
    control_mode: str = "force",
    start: float | None = None,
    early_exit: bool = True,
    spare: GraspBackend | None = None,
) -> OracleResult:
    """The paper's iterative lifting: the smallest squeeze force that lifts ``spec``, and the
    window above it (module docstring). A batched backend tries ``batch_size`` forces per
    pass: geometric steps at once, then evenly spaced interior points (multisection).

    ``control_mode="displacement"`` searches the palm travel (m) the same way, from ``start``
    (required there: e.g. the Coulomb force over the measured D) up to ``max_travel_m``; the
    result's ``force_n`` is then the smallest travel that lifted it. ``early_exit`` is
    :func:`softgrasp.envs.rig.trial.grasp_trial`'s (off: every trial runs to its end; for
    benchmarks).

    ``spare``, a second backend of one copy beside a ``backend`` of one, runs a guess of
    the next trial while ``backend`` runs the current one, on another core
    (``softgrasp.envs.rig.oracle_speculation``): the same result, trial for trial, in less wall
    time."""
    trial = trial or TrialSettings()
    cfg = settings or OracleSettings()
    if tol is not None:
        cfg = replace(cfg, tol=tol)
    b = backend.batch_size
    if control_mode == "force":
        cap, unit, noun = cfg.max_force_n, "N", "force"
        force = cfg.start_fraction * coulomb_force_n(
            spec.friction, mass_kg=spec.mass_kg, accel_m_s2=trial.lift_peak_accel_m_s2())
    else:
        if start is None or not start > 0:
            raise ValueError(f"start={start!r}: a displacement search needs a travel > 0 to"
                             " start from")
        cap, unit, noun, force = cfg.max_travel_m, "m", "travel", cfg.start_fraction * start

    def run_on(be: GraspBackend, forces: list[float]) -> list[GraspOutcome]:
        return _run_batch(be, spec, forces, trial, lattice, control_mode, early_exit)

    def search(run_trials: RunTrials) -> OracleResult:
        return iterative_lifting(run_trials, cfg, b, force, cap, unit, noun)

    if spare is None:
        return search(lambda forces: run_on(backend, forces))
    return oracle_speculation.speculative_search(search, run_on, backend, spare)
