"""Every watertight mesh becomes a rigid lattice: discretize, exact D, probe and grasp.

trimesh's primitives and seeded random convex hulls, each at three sizes, as ``shape="mesh"``
objects on the particle backend. A torus or an annulus may well fail its grasp (an outcome);
nothing may raise. About 30 s on two cores.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from softgrasp.envs.model.lattice import DEFAULT_MIN_LAYERS, DEFAULT_MIN_PARTICLES, discretize
from softgrasp.envs.model.lattice_rigidity import REASONS, RIGID_BODY_MODES, zero_energy_modes
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.model.stiffness import static_stiffness_n_per_m
from softgrasp.envs.rig.trial import OUTCOMES

pytestmark = pytest.mark.slow

HULLS = 10
# Largest extent (m) and mass (kg), inside the shipped families' ranges (0.04-0.40 kg); the
# mass grows with size so the density rule gives each size its own lattice, not a scaled copy.
SIZES = ((0.03, 0.05), (0.05, 0.1), (0.08, 0.3))
STIFFNESS_N_PER_M = 800.0
PRIMITIVES = ("cone", "torus", "capsule", "annulus", "icosphere", "box")
SHAPES = PRIMITIVES + tuple(f"hull{i}" for i in range(HULLS))


def make_mesh(name: str):
    import trimesh

    primitives = {
        "cone": lambda: trimesh.creation.cone(radius=0.02, height=0.04),
        "torus": lambda: trimesh.creation.torus(major_radius=0.02, minor_radius=0.007),
        "capsule": lambda: trimesh.creation.capsule(height=0.04, radius=0.01),
        "annulus": lambda: trimesh.creation.annulus(r_min=0.01, r_max=0.02, height=0.01),
        "icosphere": lambda: trimesh.creation.icosphere(),
        "box": lambda: trimesh.creation.box(extents=(1.0, 2.0, 3.0)),
    }
    if name in primitives:
        return primitives[name]()
    rng = np.random.default_rng(0)  # hull i is the i-th draw of one seeded stream
    for _ in range(int(name.removeprefix("hull")) + 1):
        count = int(rng.integers(6, 30))
        points = rng.normal(size=(count, 3)) * rng.uniform(0.3, 1.0, 3)
    return trimesh.convex.convex_hull(points)


@pytest.fixture(scope="module")
def mesh_files(tmp_path_factory) -> dict[str, str]:
    root = tmp_path_factory.mktemp("meshes")
    paths = {}
    for name in SHAPES:
        path = root / f"{name}.{'obj' if name in PRIMITIVES else 'stl'}"
        make_mesh(name).export(path)
        paths[name] = str(path)
    return paths


def mesh_spec(path: str, largest_m: float, mass_kg: float) -> ObjectSpec:
    import trimesh

    extents = trimesh.load(path, force="mesh").extents
    size = tuple(float(e) for e in extents / extents.max() * largest_m)
    return ObjectSpec("mesh", size, mass_kg, STIFFNESS_N_PER_M, spring_damping_n_s_per_m=0.05,
                      friction=0.6, mesh_path=path)


@pytest.mark.parametrize("largest_m, mass_kg", SIZES)
@pytest.mark.parametrize("name", SHAPES)
def test_mesh_becomes_a_rigid_lattice_that_probes_and_grasps(mesh_files, name, largest_m,
                                                             mass_kg):
    from softgrasp.envs.squeeze_lift import SqueezeLiftEnv

    spec = mesh_spec(mesh_files[name], largest_m, mass_kg)
    lat = discretize(spec)
    assert lat.num_particles >= DEFAULT_MIN_PARTICLES
    assert min(len(np.unique(lat.grid_index[:, a])) for a in range(3)) >= DEFAULT_MIN_LAYERS
    assert lat.dropped_points.shape == (lat.dropped_particles, 3)
    assert set(lat.dropped_reasons) <= set(REASONS)
    assert (lat.rigidity_note() != "") == (lat.dropped_particles > 0)
    assert lat.particle_mass_kg * lat.num_particles == pytest.approx(mass_kg, rel=1e-12)
    assert zero_energy_modes(lat.points, lat.springs) == RIGID_BODY_MODES
    # PyBullet's export needs every particle in a tetrahedron (it refused cone tips before).
    assert set(np.unique(lat.tetrahedra())) == set(range(lat.num_particles))
    d = static_stiffness_n_per_m(lat)
    assert math.isfinite(d) and d > 0
    env = SqueezeLiftEnv(backend="particles", object_family=[spec])
    try:
        obs, _ = env.reset(seed=0)
        assert np.all(np.isfinite(obs))
        _, reward, terminated, _, info = env.step(np.array([0.5], dtype=np.float32))
    finally:
        env.close()
    assert terminated and math.isfinite(reward)
    assert info["outcome"] in OUTCOMES
