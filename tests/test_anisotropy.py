"""A modulus per axis (``ObjectSpec.modulus_ratios``, envs/model/materials.py): the lattice's
springs give E r_i along each axis, exactly, at any spacing; what it cannot give is refused."""

from __future__ import annotations

import numpy as np
import pytest

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.materials import axis_elastic_constants_pa, elastic_constants_pa
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.model.stiffness import static_stiffness_n_per_m

E, SIDE = 2.0e5, 0.04
CUBE = {"shape": "box", "size_m": (SIDE,) * 3, "mass_kg": 0.064, "youngs_modulus_pa": E}
FRICTIONLESS = (1e10, 1e-3)


@pytest.mark.parametrize("ratios", [(2.0, 1.0, 1.0), (1.0, 2.0, 2.0), (1.0, 1.0, 0.2),
                                    (10.0, 1.0, 1.0)])
@pytest.mark.parametrize("cells", [2, 4, 8])
def test_a_box_squeezed_along_x_reads_its_x_modulus(ratios, cells):
    """Frictionless plates: D = E r_x A / L, what a uniaxial test along x measures."""
    spec = ObjectSpec(**CUBE, lattice_spacing_m=SIDE / cells, modulus_ratios=ratios)
    d = static_stiffness_n_per_m(discretize(spec), *FRICTIONLESS)
    assert d == pytest.approx(E * ratios[0] * SIDE, rel=1e-5)


@pytest.mark.parametrize("ratios", [(3.0, 1.0, 1.0), (1.0, 1.0, 0.1), (1.0, 4.0, 2.0)])
def test_the_constants_give_each_axis_its_modulus_and_the_softest_its_poisson_ratio(ratios):
    c, c12 = axis_elastic_constants_pa(E, 0.25, ratios)
    stiffness = np.full((3, 3), c12)
    np.fill_diagonal(stiffness, c)
    compliance = np.linalg.inv(stiffness)
    np.testing.assert_allclose(1.0 / np.diag(compliance), E * np.asarray(ratios), rtol=1e-9)
    assert c12 == pytest.approx(elastic_constants_pa(E * min(ratios), 0.25)[1])


def test_equal_ratios_are_the_isotropic_material():
    iso = discretize(ObjectSpec(**CUBE, lattice_spacing_m=SIDE / 4))
    same = discretize(ObjectSpec(**CUBE, lattice_spacing_m=SIDE / 4,
                                 modulus_ratios=(1.0, 1.0, 1.0)))
    np.testing.assert_allclose(same.spring_k_n_per_m, iso.spring_k_n_per_m, rtol=1e-9)
    assert "modulus_ratios" not in ObjectSpec(**CUBE).to_dict()
    spec = ObjectSpec(**CUBE, modulus_ratios=[2, 1, 1])
    assert ObjectSpec.from_dict(spec.to_dict()) == spec


@pytest.mark.parametrize("fields, message", [
    ({"modulus_ratios": (1.0, 2.0)}, "three ratios"),
    ({"modulus_ratios": (1.0, 0.0, 1.0)}, r"modulus_ratios\[y\]=0.0"),
    ({"modulus_ratios": (200.0, 1.0, 1.0)}, "at most 100x"),
])
def test_a_ratio_the_lattice_cannot_hold_is_refused(fields, message):
    with pytest.raises(ValueError, match=message):
        ObjectSpec(**CUBE, **fields)


def test_the_paper_mode_takes_no_ratios():
    with pytest.raises(ValueError, match="need youngs_modulus_pa"):
        ObjectSpec(shape="box", size_m=(SIDE,) * 3, mass_kg=0.064,
                   spring_stiffness_n_per_m=500.0, modulus_ratios=(2.0, 1.0, 1.0))
