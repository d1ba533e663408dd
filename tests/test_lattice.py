"""The paper's discretization: particle counts, springs, symmetry, export."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from softgrasp.envs.model.families import load_family
from softgrasp.envs.model.lattice import DEFAULT_MIN_LAYERS, SPRING_SETS, discretize
from softgrasp.envs.model.objects import OBJECTS_DIR, ObjectSpec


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


def _winding_number(point: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> float:
    """The mesh's solid angle at ``point`` over 4 pi (1 inside, 0 outside; Van Oosterom and
    Strackee's triangle formula): an inside test that shares nothing with trimesh's rays."""
    a, b, c = (vertices[faces[:, i]] - point for i in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    det = np.einsum("ij,ij->i", a, np.cross(b, c))
    dots = (np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la
            + np.einsum("ij,ij->i", c, a) * lb)
    return float(2.0 * np.arctan2(det, la * lb * lc + dots).sum() / (4.0 * math.pi))


def test_mesh_shape_discretizes():
    s = make("mesh", (0.05, 0.05, 0.06), mesh_path=str(OBJECTS_DIR / "meshes" / "pear.obj"))
    lat = discretize(s, alpha_m=0.006)
    mesh = s.mesh()
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    # Every grid point the winding number puts inside is a particle, unless the rigidity
    # rule dropped it (none on this pear).
    inside = brute_force_count(lambda x, y, z: _winding_number(np.array([x, y, z]), v, f) > 0.5,
                               s.size_m, 0.006)
    assert lat.num_particles + lat.dropped_particles == inside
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


# -- rigidity: particles the springs cannot hold are left out and recorded ---------------------
def _cube_idx(n: int, lo=(0, 0, 0)) -> np.ndarray:
    g = np.stack(np.meshgrid(*(np.arange(n),) * 3, indexing="ij"), -1).reshape(-1, 3)
    return g + np.asarray(lo)


def _held(idx: np.ndarray) -> np.ndarray:
    """Per particle of the lattice points ``idx``, why it is dropped ("" when kept)."""
    from softgrasp.envs.model.lattice import _springs
    from softgrasp.envs.model.lattice_rigidity import REASONS, held_particles

    springs = _springs(idx, SPRING_SETS)[0]
    held = held_particles(idx, springs, idx * 0.01)
    return np.array([REASONS[r] if r >= 0 else "" for r in held.reason])


def test_a_cube_loses_nothing():
    assert (_held(_cube_idx(3)) == "").all()
    lat = discretize(make("box", (0.04, 0.03, 0.05)), alpha_m=0.01)
    assert lat.dropped_particles == 0 and lat.dropped_reasons == ()
    assert lat.dropped_points.shape == (0, 3)
    assert lat.rigidity_note() == ""


def test_a_particle_dangling_on_one_spring_is_dropped():
    from softgrasp.envs.model.lattice import _springs

    idx = np.concatenate([_cube_idx(3), [[1, 1, 4]]])  # on (1, 1, 2) by one bending spring
    assert len(_springs(idx, SPRING_SETS)[0]) == len(_springs(_cube_idx(3), SPRING_SETS)[0]) + 1
    reasons = _held(idx)
    assert (reasons[:27] == "").all() and reasons[27] == "under-held"


def test_a_chain_of_under_held_particles_goes_one_after_the_other():
    from softgrasp.envs.model.lattice_rigidity import REASONS, held_particles

    # A = particle 4 has springs to 0 and 1 of the tetrahedron {0, 1, 2, 3} and one to
    # B = particle 5, which hangs on A alone. A spans 3D only through B: once B is dropped,
    # A is under-held too.
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, -1], [0, 1, -1]])
    tet = list(itertools.combinations(range(4), 2))
    springs = np.array(tet + [(4, 0), (4, 1), (4, 5)])
    held = held_particles(pts, springs, pts * 0.01)
    assert held.keep.tolist() == [True] * 4 + [False, False]
    assert [REASONS[r] for r in held.reason[4:]] == ["under-held"] * 2


def test_a_body_on_a_hinge_is_dropped():
    from softgrasp.envs.model.lattice import _springs
    from softgrasp.envs.model.lattice_rigidity import REASONS, held_particles, zero_energy_modes

    # A 2x2x2 cube and a tetrahedron {A, B, E, F} sharing its edge A-B: each particle's
    # springs span 3D, yet the tetrahedron turns about A-B.
    cube = _cube_idx(2, lo=(0, 1, 1))
    a, b = (int(np.flatnonzero((cube == p).all(axis=1))[0]) for p in ([0, 1, 1], [1, 1, 1]))
    idx = np.concatenate([cube, [[0, 0, 1], [0, 1, 0]]])
    e, f = 8, 9
    springs = np.concatenate([_springs(cube, SPRING_SETS)[0],
                              [(e, a), (e, b), (f, a), (f, b), (e, f)]])
    pts = idx * 0.01
    assert zero_energy_modes(pts, springs) == 7  # the turn about A-B
    cube_mask = np.arange(10) < 8  # a known rigid body collapses to its 6 motions: same count
    assert zero_energy_modes(pts, springs, rigid=cube_mask) == 7
    held = held_particles(idx, springs, pts)
    assert held.keep.tolist() == [True] * 8 + [False, False]
    assert [REASONS[r] for r in held.reason[8:]] == ["hinged"] * 2
    keep = held.keep
    renumber = np.cumsum(keep) - 1
    kept = springs[keep[springs].all(axis=1)]
    assert zero_energy_modes(pts[keep], renumber[kept]) == 6


def test_coarse_ellipsoid_drops_its_fin_and_records_it():
    from softgrasp.envs.model.lattice_rigidity import RIGID_BODY_MODES, zero_energy_modes
    from softgrasp.envs.model.stiffness import static_stiffness_n_per_m

    spec = make("ellipsoid", (0.02, 0.06, 0.04))
    lat = discretize(spec, alpha_m=0.008)  # the y tips are one x layer thick: a fin
    assert lat.dropped_particles == 4 and set(lat.dropped_reasons) == {"under-held"}
    assert lat.num_particles == 40
    np.testing.assert_allclose(np.abs(lat.dropped_points[:, 1]), 0.028, atol=1e-12)
    assert np.all(lat.dropped_points[:, 0] == 0.0)
    assert "4 of 44 lattice particles" in lat.rigidity_note()
    assert lat.particle_mass_kg * lat.num_particles == pytest.approx(spec.mass_kg, rel=1e-12)
    assert zero_energy_modes(lat.points, lat.springs) == RIGID_BODY_MODES
    assert np.isfinite(static_stiffness_n_per_m(lat))
    assert lat.points[:, 2].min() == 0.0
    assert (lat.points[:, 0].min() + lat.points[:, 0].max()) == pytest.approx(0.0, abs=1e-15)
    # Fewer springs make a mechanism by design: that lattice is left as built.
    partial = discretize(spec, alpha_m=0.008, spring_sets=("structural", "bending"))
    assert partial.num_particles == 44 and partial.dropped_particles == 0
    with pytest.raises(ValueError, match=r"held rigidly \(6 more are not\)"):
        discretize(spec, alpha_m=0.015)


def test_density_alpha_is_refined_when_dropping_leaves_too_few():
    size = (0.02, 0.06, 0.04)
    mass = 0.005 / 0.008**3 * make("ellipsoid", size).volume_m3()  # density alpha = 8 mm
    spec = make("ellipsoid", size, mass_kg=mass)
    lat = discretize(spec)
    assert lat.alpha_m == pytest.approx(0.008)
    assert (lat.num_particles, lat.dropped_particles) == (40, 4)
    # 44 grid points would pass min_particles=42; the 40 held ones do not: refine.
    fine = discretize(spec, min_particles=42)
    assert fine.alpha_m < 0.008 and fine.num_particles >= 42
    # ... and so does a stricter share of dropped particles.
    assert discretize(spec, max_dropped_fraction=0.05).alpha_m < 0.008
    for bad in (-0.1, 1.0, float("nan")):
        with pytest.raises(ValueError, match="max_dropped_fraction"):
            discretize(spec, max_dropped_fraction=bad)


@pytest.mark.parametrize("family", ["train", "unseen"])
def test_family_objects_lose_no_particle(family):

    rng = np.random.default_rng(0)
    fam = load_family(family)
    for _ in range(30):
        assert discretize(fam.sample(rng)).dropped_particles == 0
