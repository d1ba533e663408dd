"""A trial's early exit (envs/rig/trial.py, 'Early exit') decides nothing differently: with and
without it, every field of every outcome but the wall time is the same, on both backends."""

from __future__ import annotations

import contextlib
import dataclasses

import numpy as np
import pytest

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.bullet.backend import BulletBackend
from softgrasp.envs.physics.particles.backend import ParticleBackend
from softgrasp.envs.rig.oracle import coulomb_force_n, min_grasp_force
from softgrasp.envs.rig.trial import GraspOutcome, TrialSettings, grasp_trial

CUBE = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 500.0)
SPHERE = ObjectSpec("sphere", (0.05, 0.05, 0.05), 0.08, 400.0, friction=0.5)
SOFT_SPHERE = dataclasses.replace(SPHERE, spring_stiffness_n_per_m=150.0)
ALPHA_M = 0.02
PEAK_ACCEL = TrialSettings().lift_peak_accel_m_s2()
_CFG = TrialSettings()
# What a force-mode trial simulates at least when it runs to its end (after the approach).
FULL_TRIAL_SIM_S = _CFG.squeeze_ramp_s + _CFG.squeeze_settle_s + _CFG.lift_duration_s + _CFG.hold_s


def _same(a: GraspOutcome, b: GraspOutcome) -> bool:
    return dataclasses.replace(a, wall_time_s=0.0) == dataclasses.replace(b, wall_time_s=0.0)


def _forces(spec: ObjectSpec) -> list[float]:
    """A drop, forces around the Coulomb force (drops, slips and successes), and one high
    enough to crush."""
    fc = coulomb_force_n(spec.friction, mass_kg=spec.mass_kg, accel_m_s2=PEAK_ACCEL)
    return [0.3 * fc, 0.9 * fc, 1.2 * fc, 2.0 * fc, 60.0]


@pytest.mark.parametrize(("spec", "outcomes"), [
    (CUBE, {"dropped", "slipped", "success", "crushed"}),
    (SPHERE, {"dropped", "success", "crushed"}),
], ids=["cube", "sphere"])
def test_bullet_early_exit_changes_no_outcome(spec: ObjectSpec, outcomes: set[str]) -> None:
    lat = discretize(spec, alpha_m=ALPHA_M)
    kinds, early_ends = set(), 0
    with BulletBackend() as be:
        for force in _forces(spec):
            early = grasp_trial(be, spec, force, lattice=lat)[0]
            full = grasp_trial(be, spec, force, lattice=lat, early_exit=False)[0]
            assert _same(early, full), (force, early, full)
            kinds.add(early.outcome)
            early_ends += early.sim_time_s < 0.9 * FULL_TRIAL_SIM_S
    # The outcomes these forces give (no divergence: none of them blows up).
    assert kinds == outcomes
    assert early_ends >= 2  # a drop and a crush decided before the hold's end


def test_particle_batch_early_exit_changes_no_outcome() -> None:
    lat = discretize(SOFT_SPHERE, alpha_m=ALPHA_M)
    forces = np.array(_forces(SOFT_SPHERE))
    with contextlib.closing(ParticleBackend(batch_size=len(forces))) as be:
        early = grasp_trial(be, SOFT_SPHERE, forces, lattice=lat)
        full = grasp_trial(be, SOFT_SPHERE, forces, lattice=lat, early_exit=False)
    assert all(_same(a, b) for a, b in zip(early, full, strict=True))
    assert {"dropped", "success", "crushed"} <= {o.outcome for o in early}


@pytest.mark.slow
def test_bullet_oracle_label_is_the_same_without_early_exit() -> None:
    lat = discretize(CUBE, alpha_m=ALPHA_M)
    with BulletBackend() as be:
        early = min_grasp_force(be, CUBE, lattice=lat)
        full = min_grasp_force(be, CUBE, lattice=lat, early_exit=False)
    assert early.force_n == full.force_n and early.crush_force_n == full.crush_force_n
    assert len(early.trials) == len(full.trials)
    assert all(_same(a, b) for a, b in zip(early.trials, full.trials, strict=True))
