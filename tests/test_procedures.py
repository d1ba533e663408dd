"""The procedures' logic against closed-form truth on the analytic rig (no physics engine)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.base import GRAVITY_M_S2, lift_peak_accel_m_s2
from softgrasp.envs.rig.oracle import OracleSettings, coulomb_force_n, min_grasp_force
from softgrasp.envs.rig.probes import (
    FrictionProbeSettings,
    ProbeSettings,
    fit_line,
    measure_deformability,
    measure_friction,
)
from softgrasp.envs.rig.trial import TrialSettings, grasp_trial
from tests.analytic_rig import AnalyticRig

SPEC = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 800.0, friction=0.5)
TRIAL = TrialSettings()


def coulomb_truth(spec: ObjectSpec, trial: TrialSettings = TRIAL) -> float:
    a = lift_peak_accel_m_s2(trial.lift_height_m, trial.lift_duration_s)
    return spec.mass_kg * (GRAVITY_M_S2 + a) / (2 * spec.friction)


def test_peak_acceleration_of_the_lift_profile():
    from softgrasp.envs.physics.base import lift_profile

    t = np.linspace(0, 0.4, 40001)
    z = lift_profile(t, 0.05, 0.4)
    a = np.gradient(np.gradient(z, t), t)
    assert np.abs(a).max() == pytest.approx(lift_peak_accel_m_s2(0.05, 0.4), rel=1e-3)
    assert z[0] == 0.0 and z[-1] == pytest.approx(0.05)


@pytest.mark.parametrize("batch", [1, 3])
def test_deformability_recovers_the_spring(batch):
    res = measure_deformability(AnalyticRig(1234.0, batch_size=batch), SPEC)
    assert len(res) == batch
    for r in res:
        assert r.deformability_n_per_m == pytest.approx(1234.0, rel=1e-9)
        assert r.r_squared == pytest.approx(1.0, abs=1e-12)
        assert r.weight_n == pytest.approx(0.1 * GRAVITY_M_S2)
        np.testing.assert_allclose(r.extent_m, SPEC.size_m)
        assert len(r.forces_n) == len(ProbeSettings().forces_n)


def test_fit_line_slope_intercept_r_squared():
    x = np.array([1.0, 2.0, 3.0, 4.0])
    d, f0, r2 = fit_line(x, 3.0 * x + 0.5)
    assert (d, f0, r2) == (pytest.approx(3.0), pytest.approx(0.5), pytest.approx(1.0))
    d, f0, r2 = fit_line(x, np.array([1.0, 3.0, 2.0, 4.0]))
    assert d == pytest.approx(0.8) and r2 == pytest.approx(0.64)
    assert math.isinf(fit_line(np.ones(3), np.arange(3.0))[0])


def test_trial_outcomes():
    rig = AnalyticRig(800.0)
    f_star = coulomb_truth(SPEC)
    (low,) = grasp_trial(rig, SPEC, 0.8 * f_star)
    (good,) = grasp_trial(rig, SPEC, 1.05 * f_star)
    (crush,) = grasp_trial(rig, SPEC, 0.3 * 0.04 * 800.0)  # 30% strain
    assert low.outcome == "dropped" and not low.success
    assert good.success and good.lift_height_m == pytest.approx(TRIAL.lift_height_m)
    assert good.steady_force_n == pytest.approx(1.05 * f_star)
    assert good.palm_travel_m == pytest.approx(1.05 * f_star / 800.0 / 2)
    assert crush.crushed and crush.max_strain == pytest.approx(0.3)


def test_displacement_mode_trial():
    rig = AnalyticRig(800.0)
    travel = 1.1 * coulomb_truth(SPEC) / 800.0 / 2  # per palm, 10% over the needed force
    (res,) = grasp_trial(rig, SPEC, travel, control_mode="displacement")
    assert res.success and res.palm_travel_m == pytest.approx(travel, rel=1e-6)
    with pytest.raises(ValueError, match="control_mode"):
        grasp_trial(rig, SPEC, travel, control_mode="magic")
    with pytest.raises(ValueError, match="command"):
        grasp_trial(rig, SPEC, math.nan)


@pytest.mark.parametrize("batch", [1, 4])
def test_iterative_lifting_finds_the_coulomb_force(batch):
    res = min_grasp_force(AnalyticRig(800.0, batch_size=batch), SPEC, tol=0.01)
    truth = coulomb_truth(SPEC)
    assert res.feasible and res.monotone
    assert res.lower_force_n <= truth * 1.001 and res.force_n >= truth * 0.999
    assert (res.force_n - res.lower_force_n) / res.force_n <= 0.01
    assert res.palm_travel_m == pytest.approx(res.force_n / 800.0 / 2)


def test_batched_search_needs_fewer_passes():
    single = min_grasp_force(AnalyticRig(800.0, batch_size=1), SPEC, tol=0.005)
    batched = min_grasp_force(AnalyticRig(800.0, batch_size=8), SPEC, tol=0.005)
    assert len(batched.trials) / 8 < len(single.trials) / 2


def test_first_force_lifting_searches_downwards():
    cfg = OracleSettings(start_fraction=1.5)
    res = min_grasp_force(AnalyticRig(800.0), SPEC, settings=cfg, tol=0.02)
    assert res.lower_force_n < coulomb_truth(SPEC) <= res.force_n


def test_infeasible_object_is_flagged():
    soft = ObjectSpec("box", (0.04, 0.04, 0.04), 2.0, 50.0, friction=0.2)  # crushes first
    res = min_grasp_force(AnalyticRig(50.0 * 10), soft)
    assert not res.feasible and math.isinf(res.force_n)


def test_coulomb_force_from_mass_equals_from_weight():
    a = TRIAL.lift_peak_accel_m_s2()
    from_mass = coulomb_force_n(0.5, mass_kg=0.1, accel_m_s2=a)
    from_weight = coulomb_force_n(0.5, weight_n=0.1 * GRAVITY_M_S2, accel_m_s2=a)
    assert from_mass == pytest.approx(coulomb_truth(SPEC), rel=1e-12)
    assert from_weight == pytest.approx(from_mass, rel=1e-12)
    with pytest.raises(ValueError, match="exactly one"):
        coulomb_force_n(0.5, mass_kg=0.1, weight_n=1.0)


@pytest.mark.parametrize(
    "cls, kwargs, field",
    [
        (TrialSettings, {"lift_height_m": 0.0}, "lift_height_m"),
        (TrialSettings, {"hold_s": -1.0}, "hold_s"),
        (TrialSettings, {"drop_fraction": 1.5}, "drop_fraction"),
        (ProbeSettings, {"forces_n": (0.01,)}, "forces_n"),
        (OracleSettings, {"growth": 1.0}, "growth"),
        (OracleSettings, {"tol": 0.0}, "tol"),
    ],
)
def test_settings_reject_bad_values(cls, kwargs, field):
    with pytest.raises(ValueError, match=field):
        cls(**kwargs)


@pytest.mark.parametrize("friction", [0.3, 0.8, 1.1])
def test_slip_probe_recovers_friction(friction):
    spec = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 800.0, friction=friction)
    (mu,) = measure_friction(AnalyticRig(800.0), spec)
    assert mu == pytest.approx(friction, rel=1e-6)


def test_slip_probe_saturates_at_its_largest_friction():
    """Friction above max_friction lifts the object at the probe's force: it reads the cap."""
    spec = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 800.0, friction=1.5)
    (mu,) = measure_friction(AnalyticRig(800.0), spec)
    assert mu == pytest.approx(FrictionProbeSettings().max_friction, rel=1e-6)
