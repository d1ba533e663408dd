"""The paper's discretization: particle counts, springs, symmetry, export."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from envs.lattice import DEFAULT_MIN_LAYERS, SPRING_SETS, discretize
from envs.objects import OBJECTS_DIR, ObjectSpec


def make(shape: str, size, mass_kg: float = 0.1, k: float = 500.0, **kw) -> ObjectSpec:
    return ObjectSpec(shape, tuple(size), mass_kg, k, **kw)


def paper_count(x: float, y: float, z: float, a: float) -> float:
    """num_p = V/a^3 + sum A/a^2 + sum d/a + 1 (paper, section III)."""
    return x * y * z / a**3 + (x * y + y * z + x * z) / a**2 + (x + y + z) / a + 1


@pytest.mark.parametrize(
    "size, alpha",
    [
        ((0.04, 0.04, 0.04), 0.01),
        ((0.04, 0.06, 0.08), 0.02),
        ((0.05, 0.03, 0.07), 0.01),
        ((0.1, 0.1, 0.02), 0.005),
        ((0.03, 0.03, 0.03), 0.03),
    ],
)
def test_box_count_is_the_papers_formula(size, alpha):
    lat = discretize(make("box", size), alpha_m=alpha, max_particles=5000)
    assert lat.num_particles == round(paper_count(*size, alpha))
    assert paper_count(*size, alpha) == pytest.approx(lat.num_particles, abs=1e-6)


def brute_force_count(inside, size, alpha) -> int:
    """Independent count: walk a centred grid point by point with the analytic test."""
    counts = [int(math.floor(s / alpha + 1e-6)) + 1 for s in size]
    axes = [[(i - (n - 1) / 2) * alpha for i in range(n)] for n in counts]
    return sum(bool(inside(x, y, z)) for x, y, z in itertools.product(*axes))


def _cyl(r, length):
    return lambda x, y, z: x * x + z * z <= r * r * (1 + 1e-6) and abs(y) <= length / 2 + 1e-9


@pytest.mark.parametrize(
    "shape, size, alpha, inside",
    [
        ("sphere", (0.1, 0.1, 0.1), 0.01,
         lambda x, y, z: x * x + y * y + z * z <= 0.05**2 * (1 + 1e-6)),
        ("sphere", (0.07, 0.07, 0.07), 0.006,
         lambda x, y, z: x * x + y * y + z * z <= 0.035**2 * (1 + 1e-6)),
        ("cylinder", (0.04, 0.09, 0.04), 0.005, _cyl(0.02, 0.09)),
        ("ellipsoid", (0.04, 0.06, 0.08), 0.005,
         lambda x, y, z: (x / 0.02) ** 2 + (y / 0.03) ** 2 + (z / 0.04) ** 2 <= 1 + 1e-6),
    ],
)
def test_curved_counts_match_brute_force(shape, size, alpha, inside):
    lat = discretize(make(shape, size), alpha_m=alpha, max_particles=10_000)
    assert lat.num_particles == brute_force_count(inside, size, alpha)


@pytest.mark.parametrize("n", [3, 4, 5])
def test_cube_spring_counts_per_set(n):
    lat = discretize(make("box", (0.01 * (n - 1),) * 3), alpha_m=0.01)
    assert lat.num_particles == n**3
    expected = {
        "structural": 3 * n * n * (n - 1),
        "shear": 6 * n * (n - 1) ** 2,
        "body_diagonal": 4 * (n - 1) ** 3,
        "bending": 3 * n * n * (n - 2),
    }
    for name in SPRING_SETS:
        assert len(lat.springs_in(name)) == expected[name], name
    rest = {"structural": 1, "shear": math.sqrt(2), "body_diagonal": math.sqrt(3), "bending": 2}
    for name, ratio in rest.items():
        sel = lat.spring_set == SPRING_SETS.index(name)
        np.testing.assert_allclose(lat.rest_lengths[sel], 0.01 * ratio, rtol=1e-12)


def test_chosen_spring_sets_only():
    lat = discretize(make("box", (0.04,) * 3), alpha_m=0.01, spring_sets=("structural",))
    assert set(np.unique(lat.spring_set)) == {SPRING_SETS.index("structural")}


@pytest.mark.parametrize(
    "shape, size",
    [("box", (0.04, 0.05, 0.06)), ("sphere", (0.06,) * 3), ("cylinder", (0.05, 0.08, 0.05)),
     ("capsule", (0.04, 0.09, 0.04)), ("ellipsoid", (0.05, 0.04, 0.07))],
)
def test_placement_and_mirror_symmetry(shape, size):
    lat = discretize(make(shape, size), alpha_m=0.006, max_particles=5000)
    p = lat.points
    assert p[:, 2].min() == 0.0
    assert (p[:, 0].min() + p[:, 0].max()) == pytest.approx(0.0, abs=1e-15)
    assert (p[:, 1].min() + p[:, 1].max()) == pytest.approx(0.0, abs=1e-15)
    mirrored = p * np.array([-1.0, 1.0, 1.0])
    key = lambda q: np.round(q / lat.alpha_m, 6)  # noqa: E731 - a local rounding rule
    assert {tuple(r) for r in key(p)} == {tuple(r) for r in key(mirrored)}
    # palm-facing flags are mirror images too
    assert lat.faces_minus_x.sum() == lat.faces_plus_x.sum() > 0


def test_palm_facing_flags_on_a_box():
    lat = discretize(make("box", (0.04, 0.02, 0.02)), alpha_m=0.01)
    np.testing.assert_array_equal(lat.faces_minus_x, lat.grid_index[:, 0] == 0)
    np.testing.assert_array_equal(lat.faces_plus_x, lat.grid_index[:, 0] == 4)


def test_alpha_from_density_and_the_node_budget():
    s = make("box", (0.06, 0.06, 0.06), mass_kg=0.2)
    rho = 0.2 / 0.06**3
    lat = discretize(s, particle_mass_kg=0.002)
    assert lat.alpha_m == pytest.approx((0.002 / rho) ** (1 / 3), rel=1e-12)
    assert lat.particle_mass_kg * lat.num_particles == pytest.approx(0.2, rel=1e-12)
    heavy = make("box", (0.08, 0.08, 0.08), mass_kg=5.0)
    assert discretize(heavy, max_particles=200).num_particles <= 200
    thin = make("box", (0.06, 0.06, 0.015), mass_kg=0.01)
    assert len(np.unique(discretize(thin, particle_mass_kg=0.01).points[:, 2])) >= 3
    ball = make("ellipsoid", (0.046, 0.073, 0.067), mass_kg=0.062)  # lost its x layers once
    grid = discretize(ball).grid_index
    assert min(len(np.unique(grid[:, a])) for a in range(3)) >= DEFAULT_MIN_LAYERS
    with pytest.raises(ValueError, match="layers along every axis"):
        discretize(make("box", (0.08, 0.08, 0.01), mass_kg=0.01), particle_mass_kg=0.01,
                   min_layers=4)


def test_period_and_stable_step():
    lat = discretize(make("box", (0.04,) * 3, mass_kg=0.125, k=800.0), alpha_m=0.01)
    assert lat.oscillation_period_s() == pytest.approx(math.sqrt(0.001 / 800.0))
    assert lat.max_stable_dt_s() == pytest.approx(0.1 * math.sqrt(0.001 / 800.0))


def test_disconnected_lattice_is_refused():
    with pytest.raises(ValueError, match="smaller alpha_m"):
        discretize(make("box", (0.01, 0.01, 0.01)), alpha_m=0.01, spring_sets=("bending",))


def test_bad_discretization_arguments():
    s = make("box", (0.04,) * 3)
    with pytest.raises(ValueError, match="alpha_m"):
        discretize(s, alpha_m=-0.01)
    with pytest.raises(ValueError, match="max_particles"):
        discretize(s, alpha_m=0.001)
    with pytest.raises(ValueError, match="spring_sets"):
        discretize(s, spring_sets=("springy",))


@pytest.mark.parametrize("shape, size", [("box", (0.04, 0.03, 0.05)), ("sphere", (0.05,) * 3)])
def test_tetrahedra_fill_the_lattice(shape, size):
    lat = discretize(make(shape, size), alpha_m=0.005, max_particles=5000)
    tet = lat.tetrahedra()
    assert set(np.unique(tet)) == set(range(lat.num_particles))
    p = lat.points[tet]
    vol = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0])
    assert np.all(vol > 0)
    surface = lat.surface_mesh()
    assert surface.is_watertight
    assert surface.volume == pytest.approx(vol.sum() / 6.0, rel=1e-9)
    if shape == "box":
        assert vol.sum() / 6.0 == pytest.approx(np.prod(size), rel=1e-9)


def test_mesh_shape_discretizes():
    s = make("mesh", (0.05, 0.05, 0.06), mesh_path=str(OBJECTS_DIR / "meshes" / "pear.obj"))
    lat = discretize(s, alpha_m=0.006)
    assert 200 < lat.num_particles < 800
    assert lat.points[:, 2].min() == 0.0


@pytest.mark.parametrize(
    "shape, size", [("box", (0.04,) * 3), ("sphere", (0.05,) * 3), ("capsule", (0.04, 0.07, 0.04))]
)
def test_vtk_round_trip_through_pybullet(tmp_path, shape, size, capfd):
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

    lat = discretize(make(shape, size))
    path = lat.to_vtk_tetra(tmp_path / "lattice.vtk")
    client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        client.resetSimulation(pybullet.RESET_USE_DEFORMABLE_WORLD)
        body = client.loadSoftBody(str(path), basePosition=[0, 0, 0], mass=0.1, useMassSpring=1)
        n, nodes = client.getMeshData(body, -1, flags=pybullet.MESH_DATA_SIMULATION_MESH)
    finally:
        client.disconnect()
    assert n == lat.num_particles
    np.testing.assert_allclose(np.asarray(nodes), lat.points, atol=1e-6)
