"""Objects as materials: the springs follow from E (or a measured D), not the other way.

Checked against analytic truth: the continuum limit of the spring sets (E_100 and nu_100 of
the cubic material they make), a box between frictionless plates (D = E A / L, exact for a
union of identical cells), resolution and mass independence, and the paper mode unchanged.
"""

from __future__ import annotations

import numpy as np
import pytest

from softgrasp.envs.model.lattice import SPRING_SETS, discretize
from softgrasp.envs.model.materials import (
    cell_weights,
    elastic_constants_pa,
    set_constants_n_per_m,
)
from softgrasp.envs.model.object_family import ObjectFamily
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.model.stiffness import static_stiffness_n_per_m
from softgrasp.envs.physics.bullet.stiffness import bullet_static_stiffness_n_per_m
from softgrasp.envs.physics.particles.backend import ParticleBackend
from softgrasp.envs.physics.particles.settings import ParticleSettings, derive
from softgrasp.envs.rig.probes import measure_deformability

SIDE_M = 0.05
E_PA = 2e5


def cube(mass_kg: float = 0.1, per_side: int | None = None, **stiffness) -> ObjectSpec:
    spacing = None if per_side is None else SIDE_M / (per_side - 1)
    stiffness = stiffness or {"youngs_modulus_pa": E_PA}
    return ObjectSpec("box", (SIDE_M,) * 3, mass_kg, lattice_spacing_m=spacing, **stiffness)


@pytest.mark.parametrize("nu", [0.2, 0.25, 0.3])
def test_set_constants_give_the_material_along_the_axes(nu):
    alpha = 0.01
    k = set_constants_n_per_m(alpha, E_PA, nu, SPRING_SETS)
    c11 = (k["structural"] + (2 + 4 / 3) * k["shear"]) / alpha
    c12 = (1 + 4 / 3) * k["shear"] / alpha
    assert (c11, c12) == pytest.approx(elastic_constants_pa(E_PA, nu))
    e100 = (c11 - c12) * (c11 + 2 * c12) / (c11 + c12)
    assert e100 == pytest.approx(E_PA)
    assert c12 / (c11 + c12) == pytest.approx(nu)
    assert k["bending"] == 0.0


def test_cell_weights_count_surface_springs_by_their_cells():
    lat = discretize(cube(per_side=3))
    w, cells = cell_weights(lat.grid_index, lat.springs)
    assert cells == 8
    idx = lat.grid_index
    for s, (i, j) in enumerate(lat.springs):
        a, b = idx[i], idx[j]
        span = np.abs(a - b)
        if span.sum() == 1:  # axis spring: 4 cells around it, those inside the 2x2x2 block
            free = np.flatnonzero(span == 0)
            inside = sum(1 for f in free if a[f] == 1)  # on the middle plane of a free axis
            assert w[s] == pytest.approx(2**inside / 4)


def test_a_box_between_frictionless_plates_reads_e_a_over_l():
    lat = discretize(cube(per_side=4))
    # Frictionless plates: only x is prescribed on the faces, a uniform strain is the answer.
    k_total = lat.spring_k_n_per_m
    x = lat.points[:, 0]
    strain = 1.0 / SIDE_M  # a unit gap reduction over the width
    i, j = lat.springs.T
    d = lat.points[j] - lat.points[i]
    length = np.linalg.norm(d, axis=1)
    nu = 0.25
    u = np.stack([-strain * x, nu * strain * lat.points[:, 1],
                  nu * strain * (lat.points[:, 2] - lat.points[:, 2].mean())], axis=1)
    du = u[j] - u[i]
    tension = k_total * np.einsum("si,si->s", du, d) / length
    minus = np.flatnonzero(np.isclose(x, x.min()))
    force = np.zeros_like(lat.points)
    np.add.at(force, i, (tension / length)[:, None] * d)
    np.add.at(force, j, -(tension / length)[:, None] * d)
    free = ~(np.isclose(x, x.min()) | np.isclose(x, x.max()))
    assert np.abs(force[free]).max() < 1e-9 * E_PA * SIDE_M  # a uniform strain is in balance
    assert abs(force[minus, 0].sum()) == pytest.approx(E_PA * SIDE_M, rel=1e-9)


def test_material_d_is_independent_of_resolution_and_mass():
    d = [static_stiffness_n_per_m(discretize(cube(m, n))) for m in (0.1, 1.0)
         for n in range(3, 10)]
    assert max(d) / min(d) - 1.0 <= 0.10
    # Stick plates are stiffer than the frictionless E A / L, and converge towards it.
    assert all(v > E_PA * SIDE_M for v in d)
    assert d[0] > d[3] > d[6]


@pytest.mark.parametrize("shape", ["box", "sphere", "cylinder"])
def test_mass_changes_no_stiffness(shape):
    size = (0.05, 0.07, 0.05) if shape == "cylinder" else (0.05,) * 3
    lats = [discretize(ObjectSpec(shape, size, m, youngs_modulus_pa=E_PA)) for m in (0.05, 1.0)]
    assert np.array_equal(lats[0].points, lats[1].points)
    assert np.array_equal(lats[0].spring_k_n_per_m, lats[1].spring_k_n_per_m)
    assert lats[1].particle_mass_kg == pytest.approx(20 * lats[0].particle_mass_kg)


def test_target_mode_matches_its_d_at_any_spacing():
    for spacing in (0.012, 0.0086, 0.006):
        spec = ObjectSpec("sphere", (0.06,) * 3, 0.1, target_deformability_n_per_m=12_000.0,
                          lattice_spacing_m=spacing)
        assert static_stiffness_n_per_m(discretize(spec)) == pytest.approx(12_000.0, rel=1e-9)


@pytest.mark.parametrize("spacing", [0.015, 0.012, 0.0086])
def test_the_probe_reads_the_target_d(spacing):
    spec = ObjectSpec("sphere", (0.06,) * 3, 0.1, target_deformability_n_per_m=12_000.0,
                      lattice_spacing_m=spacing)
    measured = measure_deformability(ParticleBackend(), spec)[0].deformability_n_per_m
    assert measured == pytest.approx(12_000.0, rel=0.05)


@pytest.mark.parametrize("per_side", [3, 5])
def test_the_probe_reads_the_material_d(per_side):
    spec = cube(0.1, per_side)
    truth = static_stiffness_n_per_m(discretize(spec))
    measured = measure_deformability(ParticleBackend(), spec)[0].deformability_n_per_m
    assert measured == pytest.approx(truth, rel=0.03)


def test_damping_follows_the_stiffness():
    spec = cube(per_side=4, youngs_modulus_pa=E_PA, target_damping_n_s_per_m=1.5)
    lat = discretize(spec)
    tau = lat.spring_mu_n_s_per_m / lat.spring_k_n_per_m
    assert np.allclose(tau, tau[0])
    assert tau[0] * static_stiffness_n_per_m(lat) == pytest.approx(1.5)
    lat = discretize(cube(per_side=4, youngs_modulus_pa=E_PA, retardation_time_s=0.01))
    assert np.allclose(lat.spring_mu_n_s_per_m, 0.01 * lat.spring_k_n_per_m)


def test_bullet_gets_the_same_d():
    lat = discretize(cube(per_side=4))
    assert bullet_static_stiffness_n_per_m(lat, 0.25) == pytest.approx(
        static_stiffness_n_per_m(lat), rel=1e-9)


def test_paper_mode_is_unchanged():
    lat = discretize(ObjectSpec("box", (SIDE_M,) * 3, 0.1, 500.0))
    assert lat.uniform_springs and lat.modulus_pa is None
    assert np.all(lat.spring_k_n_per_m == 500.0)
    assert static_stiffness_n_per_m(lat) == pytest.approx(10_274, rel=1e-4)
    assert "youngs_modulus_pa" not in ObjectSpec("box", (SIDE_M,) * 3, 0.1, 500.0).to_dict()


def test_paper_mode_step_keeps_its_rounding():
    # The paper mode's published tables are bit for bit: its bound's gamma is computed as
    # lambda * mu / k, not lambda * (mu / k), which rounds differently (1 ulp of dt).
    lat = discretize(ObjectSpec("cylinder", (0.0785272686695894, 0.08, 0.0785272686695894),
                                0.09745195690831716, 414.3754228626021,
                                spring_damping_n_s_per_m=0.17488824028849465))
    d = derive(lat, ParticleSettings(), 9.81)
    m, k, mu = lat.particle_mass_kg, lat.spring_stiffness_n_per_m, lat.spring_damping_n_s_per_m
    assert d.gamma == d.lambda_s * mu / k + (d.cn + d.ct) / m
    assert d.gamma != d.lambda_s * (mu / k) + (d.cn + d.ct) / m  # the object tells them apart


@pytest.mark.parametrize(("kwargs", "message"), [
    ({}, "exactly one of"),
    ({"spring_stiffness_n_per_m": 500.0, "youngs_modulus_pa": E_PA}, "exactly one of"),
    ({"youngs_modulus_pa": E_PA, "poisson_ratio": 0.45}, r"poisson_ratio=0.45 .*\[0.2, 0.3\]"),
    ({"youngs_modulus_pa": -1.0}, "youngs_modulus_pa=-1.0"),
    ({"spring_stiffness_n_per_m": 500.0, "retardation_time_s": 0.01}, "needs youngs_modulus"),
    ({"youngs_modulus_pa": E_PA, "spring_damping_n_s_per_m": 0.1}, "paper mode's"),
    ({"youngs_modulus_pa": E_PA, "retardation_time_s": 0.01,
      "target_damping_n_s_per_m": 1.0}, "at most one"),
])
def test_bad_stiffness_is_refused_with_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ObjectSpec("box", (SIDE_M,) * 3, 0.1, **kwargs)


def test_an_implausible_modulus_needs_the_override():
    with pytest.raises(ValueError, match="youngs_modulus_pa=100.0 is outside the plausible"):
        ObjectSpec.from_dict({"shape": "box", "size_m": [SIDE_M] * 3, "mass_kg": 0.1,
                              "youngs_modulus_pa": 100.0})


def test_a_material_family_draws_in_the_stiffness_slot():
    base = {"name": "f", "shapes": ["box"], "size_m": {"low": 0.04, "high": 0.06},
            "mass_kg": {"low": 0.05, "high": 0.2}}
    paper = ObjectFamily.from_dict({**base, "spring_stiffness_n_per_m": {"low": 1e3, "high": 2e3}})
    material = ObjectFamily.from_dict({**base, "youngs_modulus_pa": {"low": 1e5, "high": 2e5},
                                       "retardation_time_s": 0.001})
    a, b = paper.sample(np.random.default_rng(3)), material.sample(np.random.default_rng(3))
    assert a.size_m == b.size_m and a.mass_kg == b.mass_kg and a.friction == b.friction
    assert b.stiffness_mode == "material" and 1e5 <= b.youngs_modulus_pa <= 2e5
    assert (b.youngs_modulus_pa - 1e5) / 1e5 == pytest.approx(
        (a.spring_stiffness_n_per_m - 1e3) / 1e3)
    with pytest.raises(ValueError, match="exactly one of"):
        ObjectFamily.from_dict(base)
