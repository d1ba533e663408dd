"""Objects of several materials (envs/model/generic/regions.py) against closed forms and FEM:
layers in series, a rigid core against scikit-fem's, the mass and its centre, the refusals,
and the regions' objects on the particle backend."""

from __future__ import annotations

import numpy as np
import pytest

from softgrasp.envs.model.families import load_family
from softgrasp.envs.model.generic import regions
from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.model.stiffness import static_stiffness_n_per_m
from softgrasp.envs.physics.particles.backend import ParticleBackend
from softgrasp.envs.rig.probes import measure_deformability

E = 2.0e5
SIDE = 0.04
CUBE = {"shape": "box", "size_m": (SIDE, SIDE, SIDE), "mass_kg": 0.064,
        "youngs_modulus_pa": E}
# Penalty plates: stiff along x, nearly free along y and z (frictionless plates).
FRICTIONLESS = (1e10, 1e-3)
RIGID_CORE = ({"kind": "core", "fraction": 0.5, "rigid": True},)


def _cube(cells: int, regions_: tuple | None = None) -> ObjectSpec:
    return ObjectSpec(**CUBE, lattice_spacing_m=SIDE / cells, regions=regions_)


@pytest.mark.parametrize("cells", [2, 4, 8])
def test_layers_across_the_squeeze_are_springs_in_series(cells):
    """Two halves of E and 4E across x between frictionless plates: 1/D = 1/D1 + 1/D2 with
    D_i = E_i A / (L / 2). The lattice sits 1.5-3% above it: the stiffer half holds back the
    softer one's lateral expansion at the interface (nu = 0.25), as a continuum does."""
    layer = ({"kind": "layer", "axis": "x", "from_fraction": 0.5, "to_fraction": 1.0,
              "youngs_modulus_pa": 4 * E},)
    d = static_stiffness_n_per_m(discretize(_cube(cells, layer)), *FRICTIONLESS)
    area, half = SIDE * SIDE, SIDE / 2
    series = 1.0 / (half / (E * area) + half / (4 * E * area))
    assert 1.0 <= d / series <= 1.035


def test_layers_along_the_palms_are_springs_in_parallel():
    """Two halves side by side along y: D = D1 + D2 = (E + 4E) (A / 2) / L, frictionless."""
    layer = ({"kind": "layer", "axis": "y", "from_fraction": 0.5, "to_fraction": 1.0,
              "youngs_modulus_pa": 4 * E},)
    d = static_stiffness_n_per_m(discretize(_cube(8, layer)), *FRICTIONLESS)
    parallel = 5 * E * (SIDE * SIDE / 2) / SIDE
    assert d / parallel == pytest.approx(1.0, abs=0.03)


def test_a_rigid_core_stiffens_a_box_by_the_fem_figure():
    """A cube with a rigid core of half its side, bonded plates: scikit-fem's D (the same
    20x core) against the lattice's at the resolutions whose planes hold the core's faces
    (4 and 8 cells). The lattice converges on it from above (+13%, then +4%)."""
    fem = pytest.importorskip("softgrasp.envs.model.fem_reference")
    pytest.importorskip("skfem")
    reference = fem.plate_stiffness_n_per_m("box", CUBE["size_m"], E, 0.25, "bonded", 8,
                                            core_fraction=0.5,
                                            core_modulus_ratio=regions.RIGID_MODULUS_RATIO)
    plain = fem.plate_stiffness_n_per_m("box", CUBE["size_m"], E, 0.25, "bonded", 8)
    assert reference / plain > 1.3
    errors = [static_stiffness_n_per_m(discretize(_cube(c, RIGID_CORE))) / reference - 1.0
              for c in (4, 8)]
    assert abs(errors[1]) < 0.06 and abs(errors[0]) < 0.15
    assert abs(errors[1]) < abs(errors[0])


def test_a_rigid_core_stiffens_a_sphere_less_than_a_box():
    """Hertz contact is local: a rigid core of half the radius raises a sphere's D by a few
    percent on the lattice (scikit-fem: 8-18% over 0.5-2 mm of gap), far less than a box's."""
    sphere = {"shape": "sphere", "size_m": (0.05,) * 3, "mass_kg": 0.065,
              "youngs_modulus_pa": E, "lattice_spacing_m": 0.05 / 8}
    alone = static_stiffness_n_per_m(discretize(ObjectSpec(**sphere)))
    cored = static_stiffness_n_per_m(discretize(ObjectSpec(**sphere, regions=RIGID_CORE)))
    assert 1.0 < cored / alone < 1.2


def test_the_mass_is_the_objects_and_a_dense_off_centre_core_moves_its_centre():
    """Total mass = mass_kg; the centre of mass moves towards a core of twice the object's
    density by (rho_c - rho) V_c d / M."""
    offset = 0.008
    core = ({"kind": "core", "fraction": 0.5, "offset_m": [offset, 0.0, 0.0],
             "youngs_modulus_pa": E, "density_kg_per_m3": 2000.0},)
    spec = ObjectSpec(**{**CUBE, "mass_kg": 0.08}, lattice_spacing_m=SIDE / 10, regions=core)
    lattice = discretize(spec)
    masses = lattice.masses_kg
    assert masses.sum() == pytest.approx(spec.mass_kg, rel=1e-12)
    com_x = float(masses @ lattice.points[:, 0] / masses.sum())
    core_volume = (0.5 * SIDE) ** 3
    own = (spec.mass_kg - 2000.0 * core_volume) / (SIDE**3 - core_volume)
    expected = (2000.0 - own) * core_volume * offset / spec.mass_kg
    assert com_x == pytest.approx(expected, rel=0.02)
    assert discretize(ObjectSpec(**CUBE)).particle_masses_kg is None
    # A region of its own modulus only leaves every particle at mass / N (the paper's rule).
    assert discretize(_cube(4, RIGID_CORE)).particle_masses_kg is None


def test_regions_change_no_homogeneous_object():
    """A spec without regions writes and hashes as before, and its lattice is the same."""
    spec = ObjectSpec(**CUBE)
    assert "regions" not in spec.to_dict()
    assert ObjectSpec.from_dict(spec.to_dict()) == spec
    cored = ObjectSpec(**CUBE, regions=RIGID_CORE)
    assert ObjectSpec.from_dict(cored.to_dict()) == cored
    assert cored.content_hash() != spec.content_hash()


@pytest.mark.parametrize("bad, message", [
    ({"kind": "blob", "youngs_modulus_pa": E}, "kind"),
    ({"kind": "core", "fraction": 0.5}, "exactly one of youngs_modulus_pa and rigid"),
    ({"kind": "core", "fraction": 1.5, "rigid": True}, "fraction=1.5"),
    ({"kind": "core", "fraction": 0.5, "axis": "x", "rigid": True}, "belongs to a layer"),
    ({"kind": "layer", "axis": "x", "from_fraction": 0.6, "to_fraction": 0.4,
      "rigid": True}, "to_fraction=0.4"),
    ({"kind": "core", "fraction": 0.9, "rigid": True, "density_kg_per_m3": 1.0e5},
     "take"),
])
def test_a_bad_region_fails_with_its_field(bad, message):
    with pytest.raises(ValueError, match=message):
        discretize(ObjectSpec(**CUBE, regions=(bad,)))


def test_regions_need_the_objects_own_material():
    with pytest.raises(ValueError, match="paper mode"):
        ObjectSpec(shape="box", size_m=(SIDE,) * 3, mass_kg=0.064,
                   spring_stiffness_n_per_m=500.0, regions=RIGID_CORE)


def test_the_bullet_backend_refuses_regions():
    bullet = pytest.importorskip("softgrasp.envs.physics.bullet.backend")
    backend = bullet.BulletBackend()
    try:
        with pytest.raises(ValueError, match="backend='particles'"):
            backend.reset(ObjectSpec(**CUBE, regions=RIGID_CORE))
    finally:
        backend.close()


def _probe_against_static(item: str) -> None:
    catalogue = load_family("generic_examples")
    family = catalogue.items[catalogue.item_names().index(item)].family
    spec = family.sample(np.random.default_rng(0))
    lattice = discretize(spec)
    k = lattice.spring_k_n_per_m
    assert k.max() / k.min() > 5.0  # the region's springs stand out
    probe = measure_deformability(ParticleBackend(), spec, lattice=lattice)[0]
    assert probe.deformability_n_per_m == pytest.approx(static_stiffness_n_per_m(lattice),
                                                        rel=0.12)


def test_the_catalogue_examples_are_probed_as_their_static_stiffness():
    """The three documented examples draw and discretize with their regions, and the probe
    on the particle backend reads the peach's static D within 12% (curved objects' probes
    miss the most, as for homogeneous spheres); the other two in the slow run."""
    catalogue = load_family("generic_examples")
    assert catalogue.item_names() == ("peach_with_stone", "filled_bottle", "layered_sponge")
    _probe_against_static("peach_with_stone")


@pytest.mark.slow
@pytest.mark.parametrize("item", ["filled_bottle", "layered_sponge"])
def test_the_larger_examples_are_probed_as_their_static_stiffness(item):
    _probe_against_static(item)


def test_a_free_lattice_of_unequal_particles_keeps_its_energy_and_momentum():
    """A cube with a dense off-centre rigid core, floating free (no gravity, no contact),
    set moving: the kinetic plus spring energy drifts by under 0.1% over 10,000 steps of
    symplectic Euler, and the mass-weighted momentum stays zero (each particle's own mass
    in the kernel)."""
    core = ({"kind": "core", "fraction": 0.5, "offset_m": [0.005, 0.0, 0.0], "rigid": True,
             "density_kg_per_m3": 3000.0},)
    spec = ObjectSpec(**{**CUBE, "mass_kg": 0.08}, lattice_spacing_m=SIDE / 4, regions=core)
    lattice = discretize(spec)
    masses = lattice.masses_kg
    assert masses.max() / masses.min() > 2.0
    backend = ParticleBackend(gravity_m_s2=0.0)
    backend.reset(spec, lattice)
    pos = backend.positions_m()[0]
    pos[:, 2] += 0.5
    vel = np.random.default_rng(0).normal(0.0, 0.01, pos.shape)
    vel -= (masses @ vel) / masses.sum()  # no net momentum
    backend.set_state(pos, vel)
    energy = []
    for _ in range(1000):
        backend.step(10)
        energy.append(float(backend.kinetic_energy_j()[0] + backend.spring_energy_j()[0]))
    energy = np.array(energy)
    assert abs(energy[-100:].mean() / energy[:100].mean() - 1.0) < 1e-3
    momentum = masses @ backend.velocities_m_s()[0]
    assert np.abs(momentum).max() < 1e-9 * masses.sum()


@pytest.mark.slow
def test_a_stiff_cube_with_a_heavy_core_is_lifted_at_its_coulomb_force():
    """Stiff and light, with a core three times the cube's own density: it still moves as a
    rigid body, so iterative lifting finds m (g + a_max) / (2 mu) with m = mass_kg, the sum
    of its unequal particles (tests/test_particles.py's rigid-limit check, with regions)."""
    from softgrasp.envs.physics.base import lift_peak_accel_m_s2
    from softgrasp.envs.rig.oracle import OracleSettings, min_grasp_force
    from softgrasp.envs.rig.trial import TrialSettings

    core = ({"kind": "core", "fraction": 0.5, "youngs_modulus_pa": 2.0e6,
             "density_kg_per_m3": 3 * 0.02 / SIDE**3},)
    spec = ObjectSpec(shape="box", size_m=(SIDE,) * 3, mass_kg=0.02, youngs_modulus_pa=2.0e6,
                      friction=0.5, lattice_spacing_m=SIDE / 4, regions=core)
    assert discretize(spec).particle_masses_kg is not None
    trial = TrialSettings(slip_tolerance_m=2e-5, lift_height_m=0.02, lift_duration_s=0.2,
                          hold_s=0.1)
    a_max = lift_peak_accel_m_s2(trial.lift_height_m, trial.lift_duration_s)
    coulomb = spec.mass_kg * (9.81 + a_max) / (2 * spec.friction)
    res = min_grasp_force(ParticleBackend(batch_size=8), spec, tol=0.02, trial=trial,
                          settings=OracleSettings(window_growth=0))
    assert res.feasible and res.monotone
    assert res.force_n == pytest.approx(coulomb, rel=0.03)
