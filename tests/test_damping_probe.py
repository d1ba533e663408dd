"""The damping probe (envs/rig/damping_probe.py): its fit, its refusal, and the particle rig."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.model.stiffness import static_stiffness_n_per_m
from softgrasp.envs.rig.damping_fit import fit_damping, lowpass
from softgrasp.envs.rig.damping_probe import (
    DampingProbeSettings,
    DampingResult,
    _schedule,
    measure_damping,
    sensor_model,
)
from tests.analytic_rig import AnalyticRig

CUBE = ObjectSpec("box", (0.04, 0.04, 0.04), mass_kg=0.1, spring_stiffness_n_per_m=500.0,
                  spring_damping_n_s_per_m=0.05, friction=0.6)


# -- the closed-form rig: f = D x + c (closing speed), read raw --------------------------------
@pytest.mark.parametrize("batch", [1, 2])
def test_analytic_rig_damping_is_recovered(batch):
    rig = AnalyticRig(stiffness_n_per_m=800.0, damping_n_s_per_m=0.4, batch_size=batch)
    results = measure_damping(rig, CUBE)
    assert len(results) == batch
    for r in results:
        assert r.fit_ok, r.reason
        assert r.damping_n_s_per_m == pytest.approx(0.4, rel=1e-6)
        assert r.stiffness_n_per_m == pytest.approx(800.0, rel=1e-6)
        assert r.sensor_lag_s == 0.0  # the rig has no sensor filter
        assert r.lifted
        assert len(r.rates_m_s) == (3 if batch == 1 else 2) and r.r_squared > 0.999


def test_analytic_rig_undamped_reads_zero():
    (r,) = measure_damping(AnalyticRig(800.0, 0.0), CUBE)
    assert r.fit_ok and abs(r.damping_n_s_per_m) < 1e-9
    assert "no measurable damping" in r.reason


def test_negative_damping_is_refused():
    (r,) = measure_damping(AnalyticRig(800.0, -0.3), CUBE)
    assert not r.fit_ok and "negative" in r.reason
    assert r.damping_n_s_per_m == pytest.approx(-0.3, rel=1e-6)  # reported as such


class NoisyRig(AnalyticRig):
    """The analytic rig with a force that has nothing to do with the gap's speed."""

    def sensors(self):
        s = super().sensors()
        rng = np.random.default_rng(int(self._t * 1e6))
        noisy = s.palm_force_n + rng.normal(0.0, 0.2, s.palm_force_n.shape)
        return dataclasses.replace(s, palm_force_n=noisy)


def test_bad_fit_is_flagged_not_zero():
    (r,) = measure_damping(NoisyRig(800.0, 0.0), CUBE)
    assert not r.fit_ok
    assert r.reason and math.isfinite(r.damping_n_s_per_m)
    assert r.damping_n_s_per_m != 0.0


def test_result_keeps_the_fields_of_the_paper_probe_and_reports_its_fit():
    new = [f.name for f in dataclasses.fields(DampingResult)]
    assert new[:5] == ["damping_n_s_per_m", "r_squared", "rates_m_s", "damped_forces_n",
                       "displacements_m"]
    (r,) = measure_damping(AnalyticRig(800.0, 0.4), CUBE)
    info = r.info()
    assert info["damping_fit_ok"] is True and "damping_reason" in info


# -- the fit on synthetic data: the sensor's lag is modelled, not fitted ------------------------
def _synthetic(c: float, tau: float, dt: float = 2e-4, stiffness: float = 1e4):
    """Runs of the probe's schedule through f = D x (1 + 30 x) + c v, sensed like the particle
    backend: y_n = y_{n-1} + (dt/tau) (f_{n-1} - y_{n-1}), the force of the step's start."""
    cfg = DampingProbeSettings()
    x_cmd, labels, _ = _schedule(1, dt, 0.002, cfg, cfg.settle_taus * tau)
    x = np.vstack([np.zeros((1, 1)), x_cmd])
    t = np.arange(len(x)) * dt
    v = np.vstack([np.zeros((1, 1)), np.diff(x, axis=0) / dt])
    raw = stiffness * x * (1.0 + 30.0 * x) + c * v
    sensed = np.empty_like(raw)
    sensed[0] = raw[0]
    a = dt / tau
    for n in range(1, len(raw)):  # input: the force at the start of the step
        sensed[n] = sensed[n - 1] + a * (raw[n - 1] - sensed[n - 1])
    windows = np.vstack([np.full((1, 1), -1), labels])
    return t, x, sensed, windows


@pytest.mark.parametrize("c", [0.0, 0.02, 0.5])
def test_fit_models_the_filter_lag(c):
    tau, dt = 0.002, 2e-4
    t, x, f, w = _synthetic(c, tau, dt)
    fit = fit_damping(t, x, f, w, sensor=(dt / tau, 1))
    assert fit["damping_n_s_per_m"] == pytest.approx(c, abs=1e-4)
    assert fit["model_r_squared"] > 0.999999
    # Ignoring the lag reads about -tau D: -20 N·s/m here, a thousand times c.
    naive = fit_damping(t, x, f, w)
    assert naive["damping_n_s_per_m"] < c - 0.8 * tau * 1e4


def test_lowpass_lag_at_constant_speed():
    dt, tau = 1e-4, 0.002
    t = np.arange(2001) * dt
    for delay, lag in ((0, tau - dt), (1, tau)):
        y = lowpass(3.0 * t, dt / tau, delay)
        assert y[-1] == pytest.approx(3.0 * (t[-1] - lag), rel=1e-9)


def test_fit_refuses_a_single_speed():
    t, x, f, w = _synthetic(0.1, 0.002)
    only = np.where(w == w.max(), w, -1)
    assert isinstance(fit_damping(t, x, f, only, (0.1, 1)), str)


def test_settings_are_validated():
    with pytest.raises(ValueError, match="two distinct speeds"):
        DampingProbeSettings(speeds_m_s=(0.01, 0.01))
    with pytest.raises(ValueError, match="compression_m"):
        DampingProbeSettings(compression_m=-0.001)
    with pytest.raises(ValueError, match="pool_copies"):
        DampingProbeSettings(pool_copies=1)


# -- the particle backend ---------------------------------------------------------------
def test_particle_cube_damping_within_ten_percent():
    from softgrasp.envs.physics.particles.backend import ParticleBackend

    lat = discretize(CUBE)
    truth = static_stiffness_n_per_m(lat) * CUBE.spring_damping_n_s_per_m / (
        CUBE.spring_stiffness_n_per_m)
    backend = ParticleBackend()
    (r,) = measure_damping(backend, CUBE, lattice=lat)
    gain, delay = sensor_model(backend, DampingProbeSettings())
    assert delay == 1 and gain == pytest.approx(backend.dt_s / 0.002)
    assert r.sensor_lag_s == pytest.approx(0.002)
    assert r.fit_ok, r.reason
    assert r.damping_n_s_per_m == pytest.approx(truth, rel=0.10)
    # The filter's lag alone would have read tens of N·s/m below.
    assert r.lag_correction_n_s_per_m > 10 * truth
    assert r.probe_time_s < 1.5


def test_particle_undamped_cube_reads_near_zero_or_says_why():
    from softgrasp.envs.physics.particles.backend import ParticleBackend

    spec = dataclasses.replace(CUBE, spring_damping_n_s_per_m=0.0)
    (r,) = measure_damping(ParticleBackend(), spec)
    assert abs(r.damping_n_s_per_m) < 0.03
    assert ("no measurable damping" in r.reason) if r.fit_ok else bool(r.reason)
