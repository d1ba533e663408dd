"""Springs that are not linear, or not elastic: strain stiffening and plastic yield.

The paper's Kelvin spring pulls with k (l - l0). Two optional laws change that, object by
object (``ObjectSpec`` fields, each spring of the object alike):

**Strain stiffening** (``stiffening_strain`` e_s, ``stiffening_ratio`` r): a foam densifies,
fruit flesh stiffens as it is squeezed. A spring compressed beyond e_s stiffens to r k:

    f = k (l - l0) + (r - 1) k min(l - l0 (1 - e_s), 0)

a bilinear law, continuous in f, whose slope is k above l0 (1 - e_s) and r k below.

**Plastic yield** (``yield_strain`` e_y): a bruise is a permanent deformation. A spring
whose elastic strain (l - l0 - p) / l0 would pass +-e_y moves its rest length by p so that
it stays at +-e_y (perfect plasticity, the return mapping of every step), and keeps p after
it is released. Stiffening then follows the moved rest length. ``permanent_strain`` reads
the largest |p| / l0 of a state.

Both are off (None) by default, and an object without them is the paper's linear spring,
bit for bit.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from softgrasp.envs.util.validation import Bounds, check_range

if TYPE_CHECKING:  # types only: objects.py imports this module
    from softgrasp.envs.model.lattice import Lattice
    from softgrasp.envs.model.objects import ObjectSpec

STRAIN_RANGE = Bounds(0.0, 0.5, False, False)
STIFFENING_RATIO_RANGE = Bounds(1.0, 100.0, False, True)
FIELDS = ("stiffening_strain", "stiffening_ratio", "yield_strain")


class SpringLaw(NamedTuple):
    """Per-spring constants of the laws; a zero-length array where a law is off."""

    knee_m: np.ndarray
    """(S,) length below which a spring stiffens, l0 (1 - e_s), m."""
    extra_n_per_m: np.ndarray
    """(S,) the added stiffness below it, (r - 1) k, N/m."""
    yield_m: np.ndarray
    """(S,) the elastic stretch at which a spring yields, e_y l0, m."""


def check_spec(spec: ObjectSpec) -> None:
    """Refuse a law given by half, or out of range, naming the field."""
    strain, ratio = spec.stiffening_strain, spec.stiffening_ratio
    if (strain is None) != (ratio is None):
        raise ValueError(f"stiffening_strain={strain!r} and stiffening_ratio={ratio!r}: give"
                         " both (the strain where a spring stiffens and by how much) or"
                         " neither")
    if strain is not None:
        check_range("stiffening_strain", strain, STRAIN_RANGE)
        check_range("stiffening_ratio", ratio, STIFFENING_RATIO_RANGE)
    if spec.yield_strain is not None:
        check_range("yield_strain", spec.yield_strain, STRAIN_RANGE)


def spring_law(lattice: Lattice) -> SpringLaw:
    """The laws' per-spring constants of ``lattice`` (its spec's fields)."""
    spec, rest, k = lattice.spec, lattice.rest_lengths, lattice.spring_k_n_per_m
    empty = np.zeros(0)
    knee = extra = yld = empty
    if spec.stiffening_strain is not None:
        knee = rest * (1.0 - float(spec.stiffening_strain))
        extra = (float(spec.stiffening_ratio) - 1.0) * k
    if spec.yield_strain is not None:
        yld = rest * float(spec.yield_strain)
    return SpringLaw(knee, extra, yld)


def stiffened(lattice: Lattice, length_m: np.ndarray, tension_n: np.ndarray,
              k_n_per_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(S,) the springs' linear tension and tangent stiffness at ``length_m`` (N, N/m) with
    strain stiffening added where the spec has it (no yield: the static truth of an
    unyielded object); unchanged otherwise, or for a bare network without a spec."""
    spec = getattr(lattice, "spec", None)
    if spec is None or spec.stiffening_strain is None:
        return tension_n, k_n_per_m
    law = spring_law(lattice)
    below = length_m < law.knee_m
    return (tension_n + law.extra_n_per_m * np.minimum(length_m - law.knee_m, 0.0),
            k_n_per_m + law.extra_n_per_m * below)


def permanent_strain(rest_m: np.ndarray, plastic_m: np.ndarray) -> np.ndarray:
    """(B,) the largest |p| / l0 of each copy's plastic rest-length changes ``plastic_m``
    (S, B; (0, B) for an object that does not yield), ``rest_m`` (S,) in the same order."""
    if plastic_m.shape[0] == 0:
        return np.zeros(plastic_m.shape[1])
    return np.max(np.abs(plastic_m) / rest_m[:, None], axis=0)
