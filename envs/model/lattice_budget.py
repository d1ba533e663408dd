"""The particle budget, applied before any lattice grid is built.

A lattice is cut from the full grid of its bounding box at spacing alpha, so the memory a
discretization needs follows the grid's point count, not the particles kept. That count is
arithmetic on the size and alpha: it is checked here before one point is allocated, so that
no input (any mass, any size, any alpha) can build an unbounded grid.

What happens above the budget depends on who chose alpha:

* alpha from density (the default): it is **coarsened**. alpha is raised until the grid fits
  ``GRID_FACTOR * max_particles`` points; the lattice's own budget loop then raises it
  further until the particles fit ``max_particles``, as it always has.
* alpha given (``alpha_m=``): it is **refused**, with the implied grid and particle counts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

# A shape fills at least this share of its bounding box in every shipped family (a sphere
# fills 52%, a torus mesh ~20%), so a grid of GRID_FACTOR * max_particles points holds every
# lattice that fits the budget; larger grids are never built.
GRID_FACTOR = 64
# Lattice points on the surface count as inside: the tolerance absorbs rounding only.
BOUNDARY_TOL = 1e-7
# Above this many times max_particles a grid is only counted, its rigidity not analysed: the
# budget loop coarsens it anyway (it could fit only if the rigidity rule dropped 7 of 8).
COUNT_ONLY_FACTOR = 8
_COARSEN_STEP = 1.01


def grid_counts(size_m: Sequence[float], alpha_m: float) -> np.ndarray:
    """Lattice points along each axis of the bounding box at spacing ``alpha_m``."""
    size = np.asarray(size_m, dtype=float)
    return np.floor(size / alpha_m * (1 + BOUNDARY_TOL) + BOUNDARY_TOL).astype(int) + 1


def grid_size(size_m: Sequence[float], alpha_m: float) -> int:
    """The bounding box's lattice point count (a Python int: it never overflows)."""
    ratios = [s / alpha_m for s in size_m]
    if not all(math.isfinite(r) and r < 1e12 for r in ratios):
        return math.inf  # type: ignore[return-value] - far above any budget
    return math.prod(int(n) for n in grid_counts(size_m, alpha_m))


def max_grid_points(max_particles: int) -> int:
    """The most grid points one discretization may build for ``max_particles``."""
    return GRID_FACTOR * int(max_particles)


def density_alpha(spec, particle_mass_kg: float, min_layers: int) -> float:
    """The paper's alpha = (m_p / rho)^(1/3), at most ``size / (min_layers - 1)``."""
    alpha = (particle_mass_kg / spec.density_kg_per_m3()) ** (1.0 / 3.0)
    return min(alpha, min(spec.size_m) / (min_layers - 1))


def fits(size_m: Sequence[float], alpha_m: float, max_particles: int) -> bool:
    """Whether the grid at ``alpha_m`` is within ``max_grid_points(max_particles)``."""
    return grid_size(size_m, alpha_m) <= max_grid_points(max_particles)


def coarsen_to_fit(size_m: Sequence[float], alpha_m: float, max_particles: int) -> float:
    """``alpha_m``, raised (never lowered) until the grid has at most
    ``max_grid_points(max_particles)`` points."""
    cap = max_grid_points(max_particles)
    if grid_size(size_m, alpha_m) <= cap:
        return alpha_m
    # The grid is at least V / alpha^3: start where that alone fits, then step up.
    alpha_m = max(alpha_m, (math.prod(size_m) / cap) ** (1.0 / 3.0))
    while grid_size(size_m, alpha_m) > cap:
        alpha_m *= _COARSEN_STEP
    return alpha_m


def refuse_grid(shape: str, size_m: Sequence[float], alpha_m: float, volume_m3: float,
                max_particles: int) -> None:
    """Raise ``ValueError`` when an explicit ``alpha_m`` implies a grid above the budget."""
    n = grid_size(size_m, alpha_m)
    cap = max_grid_points(max_particles)
    if n <= cap:
        return
    implied = volume_m3 / alpha_m**3
    raise ValueError(
        f"alpha_m={alpha_m:g} implies about {implied:.3g} particles (a grid of {n:.3g} points)"
        f" in a {shape} of size {tuple(size_m)}, above max_particles={max_particles}; refused"
        f" before building it: use alpha_m >= {(volume_m3 / max_particles) ** (1 / 3):.3g}"
        " or raise max_particles"
    )


def layers_note(spec, min_layers: int) -> str:
    """The particles implied at the coarsest alpha that keeps ``min_layers`` on every axis."""
    alpha = min(spec.size_m) / (min_layers - 1)
    return f"about {spec.volume_m3() / alpha**3:.3g} particles at alpha_m={alpha:.3g}"
