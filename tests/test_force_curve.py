"""The probe's two-slope curve (envs/model/generic/force_curve.py, ProbeSettings.curve_strain):
the fit against exact hinge lines, the simulated probe of a stiffening cube against the
static solve of its law, the env's observation and the deformability figure."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

from softgrasp.envs.labels.oracle_labels import OracleLabel  # noqa: E402
from softgrasp.envs.model.generic.force_curve import fit_force_curve, hinge_line  # noqa: E402
from softgrasp.envs.model.lattice import discretize  # noqa: E402
from softgrasp.envs.model.objects import ObjectSpec  # noqa: E402
from softgrasp.envs.model.stiffness import (  # noqa: E402
    secant_stiffness_n_per_m,
    static_stiffness_n_per_m,
)
from softgrasp.envs.physics.particles.backend import ParticleBackend  # noqa: E402
from softgrasp.envs.rig.probes import ProbeSettings, measure_deformability  # noqa: E402
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv  # noqa: E402
from softgrasp.experiments.reporting import figures  # noqa: E402

SIDE = 0.04
CUBE = {"shape": "box", "size_m": (SIDE,) * 3, "mass_kg": 0.064, "youngs_modulus_pa": 2e5,
        "lattice_spacing_m": SIDE / 4, "friction": 0.6}
KNEE, RATIO = 0.02, 4.0
CURVE = ProbeSettings(curve_strain=0.1)


def test_the_fit_recovers_an_exact_hinge_line():
    x = np.linspace(0.0, 4e-3, 12)
    f = hinge_line(x, 0.3, 5_000.0, 20_000.0, 1.7e-3)
    c = fit_force_curve(x, f)
    assert c.small_strain_n_per_m == pytest.approx(5_000.0, rel=1e-6)
    assert c.large_strain_n_per_m == pytest.approx(20_000.0, rel=1e-6)
    assert c.knee_m == pytest.approx(1.7e-3, rel=1e-6)
    assert c.stiffening == pytest.approx(4.0, rel=1e-6) and c.r_squared > 1 - 1e-9


def test_a_line_reads_one_slope_twice_and_too_few_points_are_refused():
    x = np.linspace(1e-4, 2e-3, 9)
    c = fit_force_curve(x, 0.2 + 8_000.0 * x)
    assert c.small_strain_n_per_m == pytest.approx(8_000.0, rel=1e-9)
    assert c.stiffening == pytest.approx(1.0, abs=1e-9)
    with pytest.raises(ValueError, match="needs 4 points"):
        fit_force_curve(x[:3], x[:3])


def _static_force_n(lattice, x_m: float) -> float:
    return secant_stiffness_n_per_m(lattice, x_m) * x_m


@pytest.mark.parametrize(("knee", "ratio"), [(KNEE, RATIO), (0.04, 3.0)])
def test_a_bilinear_springs_probe_reads_both_slopes(knee, ratio):
    """Below the knee the probe's D_s is the static D; above it D_l is the static tangent
    over the same compressions; the knee lies at the springs' knee strain."""
    spec = ObjectSpec(**CUBE, stiffening_strain=knee, stiffening_ratio=ratio)
    lattice = discretize(spec)
    probe = measure_deformability(ParticleBackend(), spec, CURVE, lattice)[0]
    c = probe.curve
    assert c is not None and c.r_squared > 0.9999
    assert c.small_strain_n_per_m == pytest.approx(static_stiffness_n_per_m(lattice), rel=0.04)
    a, b = c.displacements_m[-4], c.displacements_m[-1]
    tangent = (_static_force_n(lattice, b) - _static_force_n(lattice, a)) / (b - a)
    assert c.large_strain_n_per_m == pytest.approx(tangent, rel=0.05)
    assert c.knee_m / SIDE == pytest.approx(knee, rel=0.1)
    assert c.stiffening > 0.6 * ratio  # diagonal springs reach their knee later
    # The linear fit of the ladder, below the knee, is today's D, unchanged by the stage.
    plain = measure_deformability(ParticleBackend(), spec, ProbeSettings(), lattice)[0]
    assert probe.deformability_n_per_m == plain.deformability_n_per_m and plain.curve is None


def test_a_linear_cube_reads_no_stiffening():
    spec = ObjectSpec(**CUBE)
    c = measure_deformability(ParticleBackend(), spec, CURVE)[0].curve
    assert 0.85 < c.stiffening < 1.02  # what geometry softens over 10% of compression
    assert np.max(c.displacements_m) == pytest.approx(CURVE.curve_strain * SIDE, rel=0.1)


def test_the_env_observes_both_slopes_and_the_figure_draws_the_curve():
    from gymnasium.utils.env_checker import check_env

    spec = ObjectSpec(**CUBE, stiffening_strain=KNEE, stiffening_ratio=RATIO)
    env = SqueezeLiftEnv(backend="particles", object_family=[spec], probe_curve_strain=0.1)
    assert env.observation_space.shape == (13,)
    assert env.observation_names[-2:] == ("small_strain_deformability_n_per_m",
                                          "large_strain_deformability_n_per_m")
    obs, info = env.reset(seed=0)
    probe = info["probe"]
    assert obs[-2] == pytest.approx(probe["curve_small_strain_n_per_m"], rel=1e-6)
    assert obs[-1] == pytest.approx(probe["curve_large_strain_n_per_m"], rel=1e-6)
    assert obs[-1] > 2.0 * obs[-2]
    check_env(env, skip_render_check=True)
    label = OracleLabel(spec, obs, 1.0, 1e-3, True, True, 1, probe)
    d = float(static_stiffness_n_per_m(discretize(spec)))
    fig = figures.deformability_figure([label], figures.check_probes([label], [d]))
    panel = fig.axes[0]
    names = [line.get_label() for line in panel.get_lines()]
    assert "curve points" in names and any(n.startswith("two slopes") for n in names)
    assert panel.get_xlim()[1] > 1e3 * max(probe["curve_displacements_m"])
    env.close()


@pytest.mark.parametrize("kwargs", [{"curve_strain": 0.5}, {"curve_strain": -0.1},
                                    {"curve_points": 1}, {"curve_max_force_n": 0.0}])
def test_bad_curve_settings_are_refused_with_the_field(kwargs):
    (name, value), = kwargs.items()
    with pytest.raises(ValueError, match=f"{name}={value}"):
        ProbeSettings(**kwargs)


def test_a_slope_that_falls_below_zero_is_observed_at_its_floor():
    from softgrasp.envs.model.generic.force_curve import LARGE_STRAIN_FLOOR, curve_observation

    x = np.linspace(1e-4, 3e-3, 10)
    c = fit_force_curve(x, hinge_line(x, 0.0, 4_000.0, -500.0, 1.5e-3))  # a yield plateau
    assert c.large_strain_n_per_m == pytest.approx(-500.0, rel=1e-6)
    assert curve_observation(c) == pytest.approx((4_000.0, LARGE_STRAIN_FLOOR * 4_000.0))
    assert curve_observation(None) == (0.0, 0.0)


def test_a_probe_without_a_curve_keeps_the_curve_layout():
    from dataclasses import replace

    from softgrasp.envs.observation import observation_layout, probe_observation
    from softgrasp.envs.rig.damping_probe import measure_damping

    spec = ObjectSpec(**CUBE)
    backend = ParticleBackend()
    probe = measure_deformability(backend, spec, CURVE)[0]
    damping = measure_damping(backend, spec)[0]
    names, _ = observation_layout(len(probe.forces_n), False, True)
    obs, _ = probe_observation(replace(probe, curve=None), damping, None, curve=True)
    assert len(obs) == len(names) and tuple(obs[-2:]) == (0.0, 0.0)
    obs, info = probe_observation(probe, damping, None, curve=True)
    assert obs[-2] == probe.curve.small_strain_n_per_m and "curve_knee_m" in info
