"""The deformability probe against the exact static stiffness (the issue "Probe failures in
the open"): the objects it used to get grossly wrong, its fit checks, its re-probe, the tail
of its errors over a family draw (slow), and the ground truth's definition."""

from __future__ import annotations

import numpy as np
import pytest

from softgrasp.envs.model.families import load_family
from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.model.stiffness import (
    plate_contact_sets,
    secant_stiffness_n_per_m,
    static_stiffness_n_per_m,
)
from softgrasp.envs.rig.probes import ProbeSettings, check_fit, curvature, measure_deformability
from softgrasp.envs.rig.setup import RigSetup
from tests.analytic_rig import AnalyticRig

RIG = RigSetup("particles")


def unseen_draws(n: int) -> list[ObjectSpec]:
    family, rng = load_family("unseen"), np.random.default_rng(1)
    return [family.sample(rng) for _ in range(n)]


def d_error(spec: ObjectSpec) -> tuple[float, object]:
    backend = RIG.make_backend()
    try:
        (res,) = measure_deformability(backend, spec)
    finally:
        backend.close()
    return res.deformability_n_per_m / RIG.ground_truth_deformability(spec) - 1.0, res


@pytest.mark.parametrize("index, was", [(2, -0.97), (9, -0.80)])
def test_the_objects_that_toppled_now_measure_within_five_percent(index, was):
    # Unseen draw 2 (ellipsoid, 0.366 kg, k 1315) and 9 (capsule, 0.196 kg, k 256) rest on
    # one particle and toppled mid-probe: D was off by -97% and -80%.
    spec = unseen_draws(index + 1)[index]
    err, res = d_error(spec)
    assert abs(err) < 0.05, f"D error {err:+.1%} (was {was:+.0%}); {res.reason}"
    assert res.fit_ok, res.reason


def test_a_heavy_box_is_lifted_so_ground_friction_does_not_stiffen_it():
    # Train draw 26: 0.297 kg box, k 1208; on the ground it read +52%.
    family, rng = load_family("train"), np.random.default_rng(0)
    spec = [family.sample(rng) for _ in range(27)][26]
    err, res = d_error(spec)
    assert res.lifted and res.fit_ok
    assert abs(err) < 0.05


def test_curvature_and_check_fit_flag_bad_lines():
    x = np.array([1.0, 2.0, 3.0, 4.0]) * 1e-4
    ok, reason, d, r2, bend = check_fit(x, 5000.0 * x + 0.3)
    assert ok and reason == "" and d == pytest.approx(5000.0) and bend == pytest.approx(0.0)
    # Ground friction's signature: stiff first, then slipping (the heavy box above).
    stick = np.array([0.008, 0.010, 0.014, 0.021]) * 1e-3
    ok, reason, *_ = check_fit(stick, np.array([0.45, 0.95, 1.45, 1.95]))
    assert not ok and "curved" in reason
    assert curvature(stick, np.array([0.45, 0.95, 1.45, 1.95])) > 1.0
    # A toppling object: compression jumps between two forces.
    ok, reason, *_ = check_fit(np.array([0.2, 1.5, 2.1, 2.1]) * 1e-3, np.array([0.5, 1, 1.5, 2]))
    assert not ok and "R²" in reason
    ok, reason, *_ = check_fit(-x, 5000.0 * x)
    assert not ok and "no positive slope" in reason
    ok, reason, *_ = check_fit(x * 100, 5000.0 * x, width_m=0.04)
    assert not ok and "compressed" in reason
    assert curvature(x[:2], x[:2]) == 0.0  # too few points to tell


def test_a_lift_that_does_not_hold_is_flagged_and_reprobed():
    # Friction far too low to lift: the probe tries, re-probes, and says why.
    spec = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 5000.0, friction=0.02)
    (res,) = measure_deformability(AnalyticRig(5000.0), spec)
    assert not res.fit_ok and "not lifted" in res.reason and res.attempts == 2
    assert res.deformability_n_per_m == pytest.approx(5000.0, rel=1e-6)  # still measured


def test_a_clean_probe_lifts_once_and_keeps_the_number_of_forces():
    spec = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 5000.0, friction=0.5)
    cfg = ProbeSettings()
    (res,) = measure_deformability(AnalyticRig(5000.0), spec, cfg)
    assert res.fit_ok and res.lifted and res.attempts == 1 and res.reason == ""
    assert res.deformability_n_per_m == pytest.approx(5000.0, rel=1e-6)
    assert len(res.forces_n) == len(cfg.forces_n)
    assert res.hold_force_n == pytest.approx(res.forces_n[0])
    np.testing.assert_allclose(res.forces_n / res.forces_n[0],
                               np.array(cfg.forces_n) / cfg.forces_n[0])


@pytest.mark.parametrize("kwargs, field", [
    ({"forces_n": (0.8, 0.6)}, "forces_n"), ({"max_curvature": 0.0}, "max_curvature"),
    ({"min_r_squared": 1.5}, "min_r_squared"), ({"max_tilt_deg": 0.0}, "max_tilt_deg"),
    ({"lifted_fraction": 1.0}, "lifted_fraction"), ({"max_attempts": 0}, "max_attempts"),
])
def test_probe_settings_reject_bad_thresholds(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ProbeSettings(**kwargs)


def test_ground_truth_of_a_tip_is_the_tip_and_its_secant_tends_to_it():
    spec = unseen_draws(10)[9]  # the capsule: one particle at each x extreme
    lat = discretize(spec)
    minus, plus = plate_contact_sets(lat)
    assert len(minus) == len(plus) == 1
    d = static_stiffness_n_per_m(lat)
    assert secant_stiffness_n_per_m(lat, 1e-7) == pytest.approx(d, rel=1e-5)
    assert 0.9 * d < secant_stiffness_n_per_m(lat, 1e-3) < d  # softens under compression


@pytest.mark.slow
def test_no_unseen_object_is_off_by_more_than_twenty_percent():
    errors, refused = [], []
    for i, spec in enumerate(unseen_draws(40)):
        err, res = d_error(spec)
        errors.append(abs(err))
        if not res.fit_ok:
            refused.append((i, res.reason))
    assert max(errors) < 0.2, f"worst |D error| {max(errors):.1%}"
    assert np.median(errors) < 0.03
    assert len(refused) <= 2, refused
