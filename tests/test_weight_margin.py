"""A trial that must hold a heavier load (``TrialSettings.lift_weight_scale``, the SB3
agent's training margin) against Coulomb's law, and its plumbing."""

import numpy as np
import pytest

from softgrasp.agents.sb3.training_envs import training_env_kwargs
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.rig.oracle import coulomb_force_n, min_grasp_force
from softgrasp.envs.rig.setup import RigSetup
from softgrasp.envs.rig.trial import TrialSettings, grasp_trial
from tests.analytic_rig import AnalyticRig

SPEC = ObjectSpec("box", (0.05, 0.05, 0.05), 0.15, 2000.0, 0.05, friction=0.6)
SCALES = (1.0, 1.5, 2.0)


@pytest.fixture(scope="module")
def min_forces():
    rig = RigSetup("particles")
    backend = rig.make_backend()
    try:
        return rig.trial.lift_peak_accel_m_s2(), [
            min_grasp_force(backend, SPEC, tol=0.01,
                            trial=TrialSettings(lift_weight_scale=s)).force_n for s in SCALES]
    finally:
        backend.close()


def test_the_minimum_force_follows_coulomb_with_the_heavier_weight(min_forces):
    # The weight is scaled, the inertia is not: 2 mu F = m (s g + a).
    a, forces = min_forces
    bounds = [coulomb_force_n(SPEC.friction, mass_kg=SPEC.mass_kg * s, accel_m_s2=a / s)
              for s in SCALES]
    for f, c in zip(forces, bounds, strict=True):
        assert 0.9 * c <= f <= 1.05 * c
    np.testing.assert_allclose(np.array(forces[1:]) / forces[0],
                               np.array(bounds[1:]) / bounds[0], rtol=0.05)


def test_the_backend_gets_its_own_weight_back():
    rig = RigSetup("particles")
    heavy, fresh = rig.make_backend(), rig.make_backend()
    try:
        grasp_trial(heavy, SPEC, 1.5, settings=TrialSettings(lift_weight_scale=2.0))
        (after,) = grasp_trial(heavy, SPEC, 1.5)
        (own,) = grasp_trial(fresh, SPEC, 1.5)
    finally:
        heavy.close()
        fresh.close()
    assert (after.outcome, after.lift_height_m, after.steady_force_n) == (
        own.outcome, own.lift_height_m, own.steady_force_n)


def test_a_backend_without_an_inertial_load_is_refused():
    with pytest.raises(ValueError, match="lift_weight_scale=1.05.*set_inertial_load"):
        grasp_trial(AnalyticRig(800.0), SPEC, 2.0,
                    settings=TrialSettings(lift_weight_scale=1.05))


def test_a_lighter_trial_is_refused_at_construction():
    with pytest.raises(ValueError, match="lift_weight_scale"):
        TrialSettings(lift_weight_scale=0.9)


def test_training_kwargs_carry_the_margin_and_keep_the_rest():
    base = {"backend": "particles", "trial_settings": TrialSettings(hold_s=0.1)}
    assert training_env_kwargs(base, 0.0) == base
    heavier = training_env_kwargs(base, 0.05)
    assert heavier["trial_settings"] == TrialSettings(hold_s=0.1, lift_weight_scale=1.05)
    assert base["trial_settings"].lift_weight_scale == 1.0  # the caller's kwargs untouched
    assert training_env_kwargs({"backend": "particles"}, 0.1)["trial_settings"] == (
        TrialSettings(lift_weight_scale=1.1))
