"""Spring constants from a material: the lattice's continuum limit, inverted.

An :class:`~softgrasp.envs.model.objects.ObjectSpec` says how stiff it is in one of three
ways (``ObjectSpec.stiffness_mode``):

* ``"paper"``: ``spring_stiffness_n_per_m``, the k of every spring, as the paper has it.
  Its D depends on the lattice: at fixed k it grows with the particles per side.
* ``"material"``: ``youngs_modulus_pa`` E and ``poisson_ratio`` nu. The springs are set so
  that the lattice, read as a continuum, has modulus E along its axes, at any spacing.
* ``"target"``: ``target_deformability_n_per_m``, a whole-object stiffness between flat
  palms as a lab measures it. The material springs of E = 1 Pa are scaled by a static solve
  until the lattice's D equals it.

**The continuum limit.** A spring of stiffness k and length L along unit n, one per cell
of volume alpha^3, adds ``k L^2 n_i n_j n_k n_l / alpha^3`` to the stiffness tensor. For the
lattice's sets, with k_a on the axis springs and k_d on both diagonal sets::

    C11 = (k_a + (2 + 4/3) k_d) / alpha,    C12 = C44 = (1 + 4/3) k_d / alpha

(shear: C11 += 2 k_d / alpha, C12 += k_d / alpha; body diagonals: 4 k_d / (3 alpha) on
both). Central springs obey the Cauchy relation C12 = C44, so the lattice is isotropic only
at nu = 1/4. Other nu are met along the lattice axes (E_100 = E, nu_100 = nu: what a squeeze
along x reads) by a cubic material whose shear modulus is off the isotropic one by Zener's
ratio 2 nu / (1 - 2 nu); ``REPRESENTABLE_POISSON`` keeps that ratio within 2/3-3/2.
``modulus_ratios`` give each axis its own axis springs, so its own Young's modulus; the
shared diagonals keep one C12 = C44, the softest axis's (``axis_elastic_constants_pa``).
Bending springs (2 alpha struts) have no cell of their own and are left out of this mode.

**Surface cells.** The limit counts each spring once per cell; a spring on the surface
belongs to fewer cells than one inside (an edge to 1 of 4, a face diagonal on a face to 1
of 2). Each spring's constant is scaled by the share of its cells that are whole cells of
the lattice (all 8 corners are particles), so that the network is a union of identical
cells and a uniform strain is exact in it. A spring in no whole cell (a curved shape's
fringe) is counted as in one.

**Geometry.** The lattice's whole cells fill less than the object: the squeeze axis is
spanned exactly (``lattice.py`` rounds alpha so that x holds whole cells in these modes),
and the constants are scaled by the object's volume over its cells' volume, which for a box
is the cross-section's ratio. Together they make a box's frictionless D equal E A / L.

Damping follows the stiffness: each spring's Kelvin damper is ``tau k`` with tau the
material's retardation time (``retardation_time_s``, viscosity over modulus: a loss factor
tan(delta) = 2 pi f tau), or the tau that gives a target object damping
(``target_damping_n_s_per_m`` = tau D: the damping matrix is tau times the stiffness).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from scipy.optimize import fsolve

from softgrasp.envs.model.stiffness import static_stiffness_n_per_m
from softgrasp.envs.util.validation import Bounds

if TYPE_CHECKING:  # a type only: the lattice imports this module
    from softgrasp.envs.model.lattice import Lattice

DEFAULT_POISSON = 0.25
REPRESENTABLE_POISSON = Bounds(0.2, 0.3)
# Anisotropy: the largest over the smallest of the axes' moduli (a wood across and along its
# grain is ~20x; the step follows the stiffest axis).
MODULUS_RATIO_SPAN = 100.0
MODES = ("paper", "material", "target")
# The lattice's spring sets (lattice.SPRING_SETS order) each constant applies to.
_AXIS, _DIAGONALS, _BENDING = ("structural",), ("shear", "body_diagonal"), "bending"
# Per-set share of C12 (= C44) and of C11 per unit k_d / alpha (module docstring).
_C12_PER_KD = {"shear": 1.0, "body_diagonal": 4.0 / 3.0}
_C11_PER_KD = {"shear": 2.0, "body_diagonal": 4.0 / 3.0}


class SpringConstants(NamedTuple):
    """Per-spring Kelvin constants of one lattice, and the modulus they stand for."""

    stiffness_n_per_m: np.ndarray
    damping_n_s_per_m: np.ndarray
    modulus_pa: float | None
    """The lattice's modulus along its axes (the material's E, or the E a target gives);
    None in the paper mode."""


def elastic_constants_pa(youngs_modulus_pa: float, poisson_ratio: float) -> tuple[float, float]:
    """(C11, C12) of the isotropic material with these E and nu, Pa."""
    e, nu = youngs_modulus_pa, poisson_ratio
    scale = e / ((1.0 + nu) * (1.0 - 2.0 * nu))
    return scale * (1.0 - nu), scale * nu


def axis_elastic_constants_pa(youngs_modulus_pa: float, poisson_ratio: float,
                              modulus_ratios: tuple[float, float, float]
                              ) -> tuple[np.ndarray, float]:
    """(C11, C22, C33) and the one C12 (= C13 = C23 = C44, the lattice's Cauchy relation) of
    the material whose Young's modulus along axis i is E r_i: C12 is the isotropic (E r_min,
    nu)'s, so the softest axis reads nu, and each C_ii is solved so that 1 / S_ii = E r_i."""
    target = youngs_modulus_pa * np.asarray(modulus_ratios, dtype=float)
    _, c12 = elastic_constants_pa(float(target.min()), poisson_ratio)

    def miss(c: np.ndarray) -> np.ndarray:
        stiffness = np.full((3, 3), c12)
        np.fill_diagonal(stiffness, c)
        return 1.0 / np.diag(np.linalg.inv(stiffness)) / target - 1.0

    start = np.array([elastic_constants_pa(float(e), poisson_ratio)[0] for e in target])
    c, _, found, message = fsolve(miss, start, full_output=True, xtol=1e-13)
    if found != 1 or np.max(np.abs(miss(c))) > 1e-9:
        raise ValueError(f"modulus_ratios={tuple(modulus_ratios)!r} have no lattice material"
                         f" ({message}); allowed: ratios within {MODULUS_RATIO_SPAN:g}x")
    return c, float(c12)


def set_constants_n_per_m(alpha_m: float, youngs_modulus_pa: float, poisson_ratio: float,
                          spring_sets: tuple[str, ...],
                          modulus_ratios: tuple[float, float, float] | None = None
                          ) -> dict[str, float]:
    """k of each spring set in a cell deep inside a lattice of spacing ``alpha_m`` whose
    continuum limit has C11 and C12 of (E, nu) (module docstring); bending gets 0. With
    ``modulus_ratios`` the axis springs along x, y, z differ (``axis_elastic_constants_pa``):
    ``"structural"`` is then an array of three, one per axis."""
    c11, c12 = elastic_constants_pa(youngs_modulus_pa, poisson_ratio)
    if modulus_ratios is not None:
        c11, c12 = axis_elastic_constants_pa(youngs_modulus_pa, poisson_ratio, modulus_ratios)
    diagonals = [s for s in _DIAGONALS if s in spring_sets]
    if "structural" not in spring_sets or not diagonals:
        raise ValueError(f"spring_sets={spring_sets!r}: the material mode needs the structural"
                         " set and at least one diagonal set (shear, body_diagonal)")
    k_d = alpha_m * c12 / sum(_C12_PER_KD[s] for s in diagonals)
    k_a = alpha_m * c11 - k_d * sum(_C11_PER_KD[s] for s in diagonals)
    if np.any(k_a <= 0.0):
        raise ValueError(f"poisson_ratio={poisson_ratio!r} leaves the axis springs no"
                         f" stiffness; allowed: {REPRESENTABLE_POISSON.text()}")
    out = {s: k_d for s in diagonals}
    out["structural"] = k_a
    out[_BENDING] = 0.0
    return out


def cell_weights(grid_index: np.ndarray, springs: np.ndarray,
                 cell_value: Callable[[np.ndarray], np.ndarray] | None = None
                 ) -> tuple[np.ndarray, int]:
    """(S,) share of each spring's cells that are whole cells of the lattice (at least one
    cell's worth), and the number of whole cells. A spring's cells are those its segment
    lies on: 4 for an axis spring, 2 for a face diagonal, 1 for a body diagonal.

    ``cell_value`` maps cells, by the grid index (M, 3) of their lowest corner, to a value
    each (a modulus): the share then sums their values instead of counting them, and a
    spring in no whole cell takes the value of the cell at its lowest corner."""
    whole = _whole_cells(grid_index)
    a, b = grid_index[springs[:, 0]], grid_index[springs[:, 1]]
    lo, span = np.minimum(a, b), np.abs(a - b)
    free = span == 0
    present = np.zeros(len(springs))
    total = np.zeros(len(springs))
    counted = np.zeros(len(springs))
    for shift in itertools.product((-1, 0), repeat=3):
        s = np.asarray(shift)
        ok = np.all(free | (s == 0), axis=1)  # shift only along the spring's free axes
        corner = lo + s + 1
        total += ok
        if cell_value is None:
            present += ok & whole[tuple(corner.T)]
        else:
            inside = ok & whole[tuple(corner.T)]
            counted += inside
            present += np.where(inside, cell_value(lo + s), 0.0)
    if cell_value is not None:
        return np.where(counted > 0, present, cell_value(lo)) / total, int(whole.sum())
    return np.maximum(present, 1.0) / total, int(whole.sum())


def _whole_cells(grid_index: np.ndarray) -> np.ndarray:
    """Bool grid, padded by one cell: ``[o]`` is whether the cell whose lowest corner is
    grid point ``o - 1`` has all 8 corners among the particles."""
    shape = grid_index.max(axis=0) + 1
    occupied = np.zeros(shape + 2, dtype=bool)
    occupied[tuple((grid_index + 1).T)] = True
    whole = np.ones(shape + 1, dtype=bool)
    for c in itertools.product((0, 1), repeat=3):
        whole &= occupied[c[0]:c[0] + shape[0] + 1, c[1]:c[1] + shape[1] + 1,
                          c[2]:c[2] + shape[2] + 1]
    return whole


def has_whole_cell(grid_index: np.ndarray) -> bool:
    """Whether some lattice cell has all 8 corners among the particles (the material and
    target modes need one: their springs are scaled by the whole cells' volume)."""
    return len(grid_index) >= 8 and bool(_whole_cells(grid_index).any())


def material_constants(grid_index: np.ndarray, springs: np.ndarray, spring_set: np.ndarray,
                       set_names: tuple[str, ...], alpha_m: float, object_volume_m3: float,
                       youngs_modulus_pa: float, poisson_ratio: float,
                       cell_modulus: Callable[[np.ndarray], np.ndarray] | None = None,
                       modulus_ratios: tuple[float, float, float] | None = None
                       ) -> np.ndarray:
    """(S,) spring stiffnesses, N/m, of a lattice read as the material (E, nu); with
    ``cell_modulus`` (``cell_weights``' ``cell_value``, Pa), each cell of its own modulus
    times ``youngs_modulus_pa``; with ``modulus_ratios``, E r_i along axis i."""
    present = tuple(set_names[i] for i in np.unique(spring_set))
    per_set = set_constants_n_per_m(alpha_m, youngs_modulus_pa, poisson_ratio, present,
                                    modulus_ratios)
    axis_k = np.atleast_1d(per_set.pop("structural"))
    k = np.array([0.0 if name == "structural" else per_set.get(name, 0.0)
                  for name in set_names])[spring_set]
    structural = spring_set == set_names.index("structural")
    if len(axis_k) == 1:
        k[structural] = axis_k[0]
    else:  # each axis spring takes its own axis's constant
        steps = np.abs(grid_index[springs[:, 1]] - grid_index[springs[:, 0]])
        k[structural] = axis_k[np.argmax(steps[structural], axis=1)]
    weights, n_cells = cell_weights(grid_index, springs, cell_modulus)
    if n_cells == 0:
        raise ValueError(f"alpha_m={alpha_m:g} leaves no whole lattice cell in the object;"
                         " the material mode needs one: use a smaller lattice_spacing_m")
    return k * weights * (object_volume_m3 / (n_cells * alpha_m**3))


def spring_constants(lattice: Lattice, set_names: tuple[str, ...]) -> SpringConstants:
    """Each spring's k and mu for ``lattice.spec``'s stiffness mode (module docstring);
    ``set_names`` names ``lattice.spring_set``'s indices (``lattice.SPRING_SETS``)."""
    spec = lattice.spec
    n = lattice.num_springs
    if spec.stiffness_mode == "paper":
        return SpringConstants(np.full(n, float(spec.spring_stiffness_n_per_m)),
                               np.full(n, float(spec.spring_damping_n_s_per_m)), None)
    modulus = float(spec.youngs_modulus_pa) if spec.stiffness_mode == "material" else 1.0
    k = material_constants(lattice.grid_index, lattice.springs, lattice.spring_set, set_names,
                           lattice.alpha_m, spec.volume_m3(), modulus, spec.poisson,
                           modulus_ratios=spec.modulus_ratios)
    if spec.modulus_ratios is not None:  # the palms squeeze along x
        modulus *= float(spec.modulus_ratios[0])
    d = None
    if spec.stiffness_mode == "target":
        scale = float(spec.target_deformability_n_per_m) / _static_d(lattice, k)
        k, modulus, d = k * scale, modulus * scale, float(spec.target_deformability_n_per_m)
    tau = 0.0 if spec.retardation_time_s is None else float(spec.retardation_time_s)
    if spec.target_damping_n_s_per_m is not None:
        tau = float(spec.target_damping_n_s_per_m) / (d if d is not None else _static_d(lattice, k))
    return SpringConstants(k, tau * k, modulus)


def _static_d(lattice: Lattice, k: np.ndarray) -> float:
    """The rigid-plate D of ``lattice`` with spring stiffnesses ``k``."""
    trial = replace(lattice, spring_k_n_per_m=k, spring_mu_n_s_per_m=np.zeros_like(k),
                    spring_stiffness_n_per_m=float(k.max()), modulus_pa=1.0)
    return static_stiffness_n_per_m(trial)
