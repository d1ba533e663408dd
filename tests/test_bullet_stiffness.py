"""Bullet's ground-truth D: the static solve of its own spring network."""

from __future__ import annotations

import re

import numpy as np
import pytest

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.model.stiffness import assemble_stiffness
from softgrasp.envs.physics.bullet.backend import BulletBackend, BulletSettings
from softgrasp.envs.physics.bullet.quiet import BulletClient
from softgrasp.envs.physics.bullet.quiet import pybullet as p
from softgrasp.envs.physics.bullet.stiffness import (
    bending_pairs,
    bullet_constants,
    bullet_damping_n_s_per_m,
    bullet_static_stiffness_n_per_m,
    network_stiffness_matrix,
    tet_edges,
)
from softgrasp.envs.rig.setup import RigSetup

K = 1000.0
# One cubic cell: 8 nodes, all on the x faces, so every node is held by the plates.
CELL = ObjectSpec("box", (0.02, 0.02, 0.02), 0.05, K, 0.1, friction=0.6)
CELL_ALPHA_M = 0.02
SPHERE = ObjectSpec("sphere", (0.06, 0.06, 0.06), 0.1, 500.0, 0.05, friction=0.6)


@pytest.mark.parametrize("bending_fraction", [0.0, 0.25, 1.0])
def test_one_cell_is_the_sum_of_its_crossing_links(bending_fraction: float) -> None:
    # Every node held: D = sum over links joining the two x faces of k_s n_x^2. Kuhn's
    # split gives the 4 x edges (n_x^2 = 1), one diagonal of each of the 4 faces along x
    # (1/2) and one body diagonal (1/3) at k; the bending links are the cell's other 4 face
    # diagonals (1/2) and 3 body diagonals (1/3) at f k: D = (4 + 2 + 1/3) k + (2 + 1) f k.
    lat = discretize(CELL, alpha_m=CELL_ALPHA_M)
    assert len(tet_edges(lat)) == 12 + 6 + 1
    assert len(bending_pairs(lat.num_particles, tet_edges(lat))) == 28 - 19
    truth = (19.0 / 3.0 + 3.0 * bending_fraction) * K
    assert bullet_static_stiffness_n_per_m(lat, bending_fraction) == pytest.approx(truth,
                                                                                   rel=1e-12)


@pytest.mark.parametrize("bending_fraction", [0.0, 0.25, 1.0])
def test_bullet_damps_every_link_of_one_cell_alike(bending_fraction: float) -> None:
    # Bullet's dampers are every link at the one mu, the bending links too: the cell's
    # damping is (19/3 + 3) mu with bending links, 19/3 mu without, whatever their k.
    lat = discretize(CELL, alpha_m=CELL_ALPHA_M)
    mu = bullet_constants(lat, bending_fraction)[1]
    links = 19.0 / 3.0 + (3.0 if bending_fraction > 0 else 0.0)
    assert bullet_damping_n_s_per_m(lat, bending_fraction) == pytest.approx(links * mu,
                                                                            rel=1e-12)


def test_bullet_damps_a_material_object_more_than_its_kelvin_relation() -> None:
    # Without bending links the dampers are the springs' shape: c = mu / k D exactly. The
    # bending links carry a quarter of k but all of mu, so the object's damping exceeds it.
    spec = ObjectSpec("box", (0.04,) * 3, 0.064, youngs_modulus_pa=2e5,
                      retardation_time_s=2e-3, lattice_spacing_m=0.01)
    lat = discretize(spec)
    kelvin = 2e-3 * bullet_static_stiffness_n_per_m(lat, 0.0)
    assert bullet_damping_n_s_per_m(lat, 0.0) == pytest.approx(kelvin, rel=1e-9)
    assert bullet_damping_n_s_per_m(lat, 0.25) > 2.0 * kelvin
    undamped = ObjectSpec("box", (0.04,) * 3, 0.064, youngs_modulus_pa=2e5,
                          lattice_spacing_m=0.01)
    assert bullet_damping_n_s_per_m(discretize(undamped), 0.25) == 0.0


@pytest.mark.parametrize("bending_fraction", [0.0, 0.25, 1.0])
def test_the_object_damping_map_gives_bullet_the_kelvin_damping(bending_fraction: float) -> None:
    # damping_map="object": Bullet's own damping, every link at mu, is mu / k D of its
    # network: the one cell's (19/3 + 3 f) mu_paper, the material cube's tau D.
    cell = discretize(CELL, alpha_m=CELL_ALPHA_M)
    paper = (19.0 / 3.0 + 3.0 * bending_fraction) * CELL.spring_damping_n_s_per_m
    assert bullet_damping_n_s_per_m(cell, bending_fraction, "object") == pytest.approx(
        paper, rel=1e-12)
    spec = ObjectSpec("box", (0.04,) * 3, 0.064, youngs_modulus_pa=2e5,
                      retardation_time_s=2e-3, lattice_spacing_m=0.01)
    lat = discretize(spec)
    kelvin = 2e-3 * bullet_static_stiffness_n_per_m(lat, bending_fraction)
    assert bullet_damping_n_s_per_m(lat, bending_fraction, "object") == pytest.approx(
        kelvin, rel=1e-9)
    # The map changes mu only: k, and with it D, stay.
    assert (bullet_constants(lat, bending_fraction, "object")[0]
            == bullet_constants(lat, bending_fraction)[0])


def test_a_bad_damping_map_fails_with_its_field() -> None:
    with pytest.raises(ValueError, match="damping_map='springs'"):
        BulletSettings(damping_map="springs")


def test_network_matrix_of_the_lattice_springs_is_the_particle_matrix() -> None:
    lat = discretize(SPHERE)
    k = np.full(len(lat.springs), lat.spring_stiffness_n_per_m)
    ours = network_stiffness_matrix(lat.points, lat.springs, k)
    assert abs(ours - assemble_stiffness(lat)).max() == 0.0


def test_tet_edges_are_the_links_bullet_loads(tmp_path, capfd: pytest.CaptureFixture[str]) -> None:
    lat = discretize(SPHERE)
    vtk = lat.to_vtk_tetra(tmp_path / "sphere.vtk")
    client = BulletClient(connection_mode=p.DIRECT)
    try:
        client.resetSimulation(p.RESET_USE_DEFORMABLE_WORLD)
        capfd.readouterr()
        client.loadSoftBody(str(vtk), mass=0.1, useMassSpring=1, useBendingSprings=0,
                            springElasticStiffness=500.0, useNeoHookean=0)
        printed = capfd.readouterr().out
    finally:
        client.disconnect()
    assert int(re.search(r"Links:\s*(\d+)", printed).group(1)) == len(tet_edges(lat))


# Squeeze force (N) -> the relative tolerance on F / x against the solve. Measured with the
# default settings (f = 0.25) after a 0.6 s hold: -13.4% at 1 N, -2.2% at 2 N, -2.1% at 4 N.
# At 1 N the hold has not settled (-6.6% after 1.2 s), so that bound is looser, not tighter.
SECANT_TOLERANCE = {1.0: 0.15, 2.0: 0.03, 4.0: 0.03}
HOLD_S = 0.6


@pytest.mark.parametrize("force", sorted(SECANT_TOLERANCE))
def test_bullet_squeezed_statically_reads_its_truth(force: float) -> None:
    # The cell resting on the ground, squeezed in place and held: the secant F / x of the
    # x faces against the solve (the probe's ladder reads the slope instead, which Bullet's
    # creep makes noisier).
    lat = discretize(CELL, alpha_m=CELL_ALPHA_M)
    settings = BulletSettings()
    with BulletBackend(settings) as b:
        rest = b.reset(CELL, lat)
        x0 = b.positions_m()[0][:, 0]
        b.squeeze_gap(rest.bbox_max_m[0, 0] - rest.bbox_min_m[0, 0], 0.2)
        b.advance(0.05)
        b.squeeze_force(force, 0.05)
        b.advance(HOLD_S)
        x = b.positions_m()[0][:, 0]
    plus, minus = lat.faces_plus_x, lat.faces_minus_x
    squeeze = (x0[plus].mean() - x0[minus].mean()) - (x[plus].mean() - x[minus].mean())
    truth = bullet_static_stiffness_n_per_m(lat, settings.bending_fraction)
    assert force / squeeze == pytest.approx(truth, rel=SECANT_TOLERANCE[force])


def test_rig_setup_truth_is_the_solve_with_its_settings() -> None:
    settings = BulletSettings(bending_fraction=0.5)
    rig = RigSetup("bullet", backend_kwargs={"settings": settings})
    assert rig.ground_truth_deformability(SPHERE) == bullet_static_stiffness_n_per_m(
        discretize(SPHERE), 0.5)
