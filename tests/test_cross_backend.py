"""The paper's procedures on PyBullet, and PyBullet against the particle system."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import spearmanr

from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics import make_backend
from softgrasp.envs.rig.oracle import coulomb_force_n, min_grasp_force
from softgrasp.envs.rig.probes import measure_deformability
from softgrasp.envs.rig.trial import TrialSettings

# A stiff, light cube: the rigid limit in which F* is the Coulomb force m (g + a_max) / (2 mu).
STIFF = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 2000.0, 0.05, friction=0.5)
STIFFNESSES = (250.0, 500.0, 1000.0, 2000.0, 4000.0)


def cube(k: float) -> ObjectSpec:
    return ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, k, 0.05, friction=0.5)


@pytest.fixture(scope="module")
def bullet():
    rig = make_backend("bullet")
    yield rig
    rig.close()


def test_bullet_deformability_is_linear_and_scales_with_k(bullet):
    soft, stiff = (measure_deformability(bullet, cube(k))[0] for k in (500.0, 1000.0))
    for res in (soft, stiff):
        assert res.r_squared >= 0.99
        strain = res.displacements_m.max() / 0.04
        assert strain < 0.10
    assert stiff.deformability_n_per_m / soft.deformability_n_per_m == pytest.approx(2.0, rel=0.1)


@pytest.mark.slow
def test_bullet_oracle_is_the_coulomb_force_for_a_stiff_light_cube(bullet):
    trial = TrialSettings()
    res = min_grasp_force(bullet, STIFF, tol=0.02, trial=trial)
    truth = coulomb_force_n(STIFF.friction, mass_kg=STIFF.mass_kg,
                            accel_m_s2=trial.lift_peak_accel_m_s2())
    assert res.feasible
    assert res.force_n == pytest.approx(truth, rel=0.05)


@pytest.mark.slow
def test_deformability_ranks_alike_in_both_backends(bullet):
    particles = make_backend("particles")
    d_bullet = [measure_deformability(bullet, cube(k))[0].deformability_n_per_m
                for k in STIFFNESSES]
    d_particles = [measure_deformability(particles, cube(k))[0].deformability_n_per_m
                   for k in STIFFNESSES]
    particles.close()
    assert spearmanr(d_bullet, d_particles).statistic == pytest.approx(1.0)
    assert np.all(np.diff(d_bullet) > 0) and np.all(np.diff(d_particles) > 0)


@pytest.mark.slow
def test_stiff_cube_oracle_agrees_across_backends(bullet):
    particles = make_backend("particles")
    f_particles = min_grasp_force(particles, STIFF, tol=0.02).force_n
    particles.close()
    f_bullet = min_grasp_force(bullet, STIFF, tol=0.02).force_n
    assert f_bullet / f_particles == pytest.approx(1.0, rel=0.10)
