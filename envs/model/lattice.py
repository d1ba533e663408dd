"""The paper's discretization (section III, "Discretizing the Object").

An object is sampled on a cubic space lattice of spacing alpha: the particle psi_ijk sits at
lattice point (a, b, c) when that point lies inside the shape, else psi_ijk is empty. Springs
join lattice neighbours, each with its rest length, and form the Kelvin network of Fig. 3.

How alpha is chosen when it is not given (the paper derives it from density; in the
material and target modes a fixed number of cells across x instead, ``_default_alpha``):
one particle of nominal mass m_p per lattice cell, so alpha = (m_p / rho)^(1/3) with
rho = mass / volume. alpha is then clamped: at most ``size / (min_layers - 1)`` along the
smallest extent and shrunk by 10% steps until the lattice keeps ``min_layers`` distinct
coordinates along every axis (curved shapes lose outer layers to the inside test) and at
least ``min_particles`` particles, then raised until the particle count fits ``max_particles``
(the node budget of the backends), which bounds the grid before it is built (lattice_budget.py).
Points the springs cannot hold rigidly (a cone's tip) are left out, and recorded in
``Lattice.dropped_points`` / ``dropped_reasons``: see ``envs/model/lattice_rigidity.py``.

For a box of sides X, Y, Z that are multiples of alpha the count equals the paper's formula
V/alpha^3 + sum A/alpha^2 + sum d/alpha + 1 = (X/alpha + 1)(Y/alpha + 1)(Z/alpha + 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from softgrasp.envs.model import lattice_budget as budget
from softgrasp.envs.model import lattice_export
from softgrasp.envs.model.generic import regions
from softgrasp.envs.model.lattice_export import lookup_grid as _lookup_grid
from softgrasp.envs.model.lattice_rigidity import REASONS, dropped_note, held_particles
from softgrasp.envs.model.materials import has_whole_cell, spring_constants
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.util.validation import Bounds, check_range

DEFAULT_PARTICLE_MASS_KG = 0.005
DEFAULT_MAX_PARTICLES = 2000
DEFAULT_MIN_LAYERS = 3
# A 4-6 cm sphere at the density rule's alpha keeps 7 particles (a star: one centre, six
# tips); the particle backend's step bound, measured on cubes, does not hold for it and it
# blew up on the ground. 20 particles gives every shape a body, not a star.
DEFAULT_MIN_PARTICLES = 20
# A lattice that loses more than this share of its particles to the rigidity rule (see
# envs/model/lattice_rigidity.py) has lost the object's shape: the density alpha is refined instead.
DEFAULT_MAX_DROPPED_FRACTION = 0.1
# The material and target modes' default resolution (a numerical setting: their springs
# follow from the material at any spacing): 3 particles across a box, whose D is within 4%
# of 9's (docs/materials.md) at the paper tracks' particle counts; an even count of cells,
# so a sphere meets the palms at its poles. min_layers and min_particles refine it.
MATERIAL_CELLS_ACROSS = 2
# Cells across an object's thinnest region (a core, a wall, a layer) at the default spacing.
REGION_CELLS_ACROSS = 2
_DROPPED_FRACTION_RANGE = Bounds(0.0, 1.0, True, False)
# Explicit integration of a mass-spring network is only trusted well below the period
# T0 = sqrt(m/k) (the paper's dt << T0); dt <= T0/10 (docs/measurements.md, 'Design notes').
EXPLICIT_DT_FRACTION = 0.1
_BUDGET_GROWTH = 1.01
_LAYER_SHRINK = 0.9

SPRING_SETS = ("structural", "shear", "body_diagonal", "bending")
_OFFSETS: dict[str, tuple[tuple[int, int, int], ...]] = {
    "structural": ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    "shear": ((1, 1, 0), (1, -1, 0), (1, 0, 1), (1, 0, -1), (0, 1, 1), (0, 1, -1)),
    "body_diagonal": ((1, 1, 1), (1, 1, -1), (1, -1, 1), (1, -1, -1)),
    "bending": ((2, 0, 0), (0, 2, 0), (0, 0, 2)),
}
# The sets that make every Kuhn tet a rigid tetrahedron. A lattice without one of them is a
# mechanism by design (a study of fewer springs), not by its shape: it is left as built.
_RIGID_SETS = frozenset({"structural", "shear", "body_diagonal"})


@dataclass(frozen=True, eq=False)
class Lattice:
    """Particles and Kelvin springs of one discretized object (SI units).

    Attributes:
        points: (N, 3) rest positions in m; lowest particle at z = 0, centred on x = y = 0.
        grid_index: (N, 3) integer lattice coordinates (i, j, k) of each particle.
        springs: (S, 2) particle indices joined by a spring.
        rest_lengths: (S,) rest length l0 of each spring, m.
        spring_set: (S,) index into ``SPRING_SETS`` naming each spring's set.
        alpha_m: lattice spacing.
        particle_mass_kg: m of every particle (the object's mass / N); their mean when
            ``particle_masses_kg`` is given.
        particle_masses_kg: (N,) each particle's mass where they differ (an object with
            regions of their own density, ``envs/model/generic/regions.py``), else None.
        spring_stiffness_n_per_m, spring_damping_n_s_per_m: the paper's k and mu of every
            spring; in the material and target modes the largest k and the mu of its spring.
        spring_k_n_per_m, spring_mu_n_s_per_m: (S,) k and mu of each spring
            (``envs/model/materials.py``).
        modulus_pa: the modulus the springs stand for (material and target modes), or None.
        faces_minus_x, faces_plus_x: (N,) particles with no neighbour towards -x / +x: the
            ones the -x and +x palms meet.
        spec: the object discretized.
        dropped_points: (D, 3) rest positions, in the same frame as ``points``, of the lattice
            points inside the shape that the springs could not hold rigidly and that were
            left out (see ``envs/model/lattice_rigidity.py``); empty for almost every object.
        dropped_reasons: (D,) why each was left out, one of ``lattice_rigidity.REASONS``:
            ``"under-held"`` (its springs do not span 3D) or ``"hinged"`` (off the largest
            rigid body, e.g. joined to it through one particle or one line).
    """

    points: np.ndarray
    grid_index: np.ndarray
    springs: np.ndarray
    rest_lengths: np.ndarray
    spring_set: np.ndarray
    alpha_m: float
    particle_mass_kg: float
    spring_stiffness_n_per_m: float
    spring_damping_n_s_per_m: float
    faces_minus_x: np.ndarray
    faces_plus_x: np.ndarray
    spec: ObjectSpec
    dropped_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    dropped_reasons: tuple[str, ...] = ()
    spring_k_n_per_m: np.ndarray | None = None
    spring_mu_n_s_per_m: np.ndarray | None = None
    modulus_pa: float | None = None
    particle_masses_kg: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name, value in (("spring_k_n_per_m", self.spring_stiffness_n_per_m),
                            ("spring_mu_n_s_per_m", self.spring_damping_n_s_per_m)):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full(len(self.springs), float(value)))

    @property
    def uniform_springs(self) -> bool:
        """Whether every spring has the same k and mu (the paper's model)."""
        return self.modulus_pa is None

    @property
    def masses_kg(self) -> np.ndarray:
        """(N,) each particle's mass, kg."""
        if self.particle_masses_kg is None:
            return np.full(self.num_particles, self.particle_mass_kg)
        return self.particle_masses_kg

    @property
    def lightest_particle_kg(self) -> float:
        """The smallest particle mass (the step bound's), kg."""
        if self.particle_masses_kg is None:
            return self.particle_mass_kg
        return float(self.particle_masses_kg.min())

    @property
    def num_particles(self) -> int:
        return int(self.points.shape[0])

    @property
    def dropped_particles(self) -> int:
        """How many lattice points inside the shape the rigidity rule left out."""
        return len(self.dropped_reasons)

    def rigidity_note(self) -> str:
        """One sentence for a report on the particles left out, or "" when none was."""
        return dropped_note(self.spec.shape, self.num_particles, self.dropped_reasons)

    @property
    def num_springs(self) -> int:
        return int(self.springs.shape[0])

    def springs_in(self, name: str) -> np.ndarray:
        """The (s, 2) springs of one set, e.g. ``springs_in("shear")``."""
        if name not in SPRING_SETS:
            raise ValueError(f"spring set {name!r} is unknown; allowed: {SPRING_SETS}")
        return self.springs[self.spring_set == SPRING_SETS.index(name)]

    def oscillation_period_s(self) -> float:
        """The paper's T0 = sqrt(m / k) of one particle on one spring (the stiffest)."""
        return math.sqrt(self.lightest_particle_kg / self.spring_stiffness_n_per_m)

    def max_stable_dt_s(self) -> float:
        """Largest explicit timestep this lattice accepts: T0 / 10."""
        return EXPLICIT_DT_FRACTION * self.oscillation_period_s()

    # -- export (lattice_export.py) ------------------------------------------------------
    def tetrahedra(self) -> np.ndarray:
        """(T, 4) positively oriented tetrahedra covering every particle
        (``lattice_export.tetrahedra``)."""
        return lattice_export.tetrahedra(self)

    def to_vtk_tetra(self, path: str | Path) -> Path:
        """A legacy ASCII VTK grid of the tetrahedra, node i = particle i
        (``lattice_export.to_vtk_tetra``)."""
        return lattice_export.to_vtk_tetra(self, path)

    def surface_mesh(self, points: np.ndarray | None = None):
        """A trimesh of the tetrahedra's boundary faces, vertex i = particle i (pass deformed
        ``points`` to draw a simulated state; ``lattice_export.surface_mesh``)."""
        return lattice_export.surface_mesh(self, points)


def _grid_points(spec: ObjectSpec, alpha_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Lattice points inside the shape: the paper's psi_ijk, centred on the object."""
    counts = budget.grid_counts(spec.size_m, alpha_m)
    axes = [(np.arange(n) - (n - 1) / 2.0) * alpha_m for n in counts]
    idx = np.stack(np.meshgrid(*(np.arange(n) for n in counts), indexing="ij"), -1).reshape(-1, 3)
    pts = np.stack([axes[a][idx[:, a]] for a in range(3)], axis=1)
    inside = spec.contains(pts, tol_m=budget.BOUNDARY_TOL * alpha_m)
    return pts[inside], idx[inside]


def _layers(idx: np.ndarray) -> int:
    """Fewest distinct lattice coordinates along any axis."""
    return min(len(np.unique(idx[:, a])) for a in range(3)) if len(idx) else 0


class _Grid(NamedTuple):
    """Lattice points inside the shape at one alpha, after the rigidity rule."""

    pts: np.ndarray
    idx: np.ndarray
    springs: np.ndarray
    sets: np.ndarray
    connected: bool
    dropped_pts: np.ndarray
    dropped_reasons: tuple[str, ...]

    def dropped_fraction(self) -> float:
        return len(self.dropped_reasons) / max(len(self.pts) + len(self.dropped_reasons), 1)


def _held(pts: np.ndarray, idx: np.ndarray, spring_sets: tuple[str, ...],
          count_only_above: float = math.inf) -> _Grid:
    """Grid points (``_grid_points``) and their springs, less those the springs cannot hold;
    only the points when there are more than ``count_only_above`` (the budget loop's case)."""
    if len(pts) > count_only_above:
        return _Grid(pts, idx, np.zeros((0, 2), np.int64), np.zeros(0, np.int8), False, pts[:0], ())
    springs, sets = _springs(idx, spring_sets)
    connected = len(pts) > 0 and _components(len(pts), springs) == 1
    none = np.zeros((0, 3))
    if not connected or not _RIGID_SETS <= set(spring_sets):
        return _Grid(pts, idx, springs, sets, connected, none, ())
    held = held_particles(idx, springs, pts)
    if held.keep.all():
        return _Grid(pts, idx, springs, sets, connected, none, ())
    keep = held.keep
    springs, sets = _springs(idx[keep], spring_sets)
    reasons = tuple(REASONS[r] for r in held.reason[~keep])
    return _Grid(pts[keep], idx[keep], springs, sets, bool(keep.any()), pts[~keep], reasons)


def _springs(idx: np.ndarray, spring_sets: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(S, 2) springs joining lattice neighbours of the chosen sets, and each one's set id."""
    if len(idx) == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int8)
    idx = idx - idx.min(axis=0)
    lookup = _lookup_grid(idx)
    springs, sets = [], []
    for set_id, name in enumerate(SPRING_SETS):
        if name not in spring_sets:
            continue
        for off in _OFFSETS[name]:
            j = lookup[tuple((idx + off).T)] if min(off) >= 0 else _shifted(lookup, idx, off)
            keep = j >= 0
            springs.append(np.stack([np.flatnonzero(keep), j[keep]], axis=1))
            sets.append(np.full(int(keep.sum()), set_id, dtype=np.int8))
    return np.concatenate(springs).astype(np.int64), np.concatenate(sets)


def _enough(g: _Grid, min_layers: int, min_particles: int, max_dropped: float,
            need_cell: bool) -> bool:
    return (g.connected and _layers(g.idx) >= min_layers and len(g.pts) >= min_particles
            and g.dropped_fraction() <= max_dropped
            and (not need_cell or has_whole_cell(g.idx)))


def discretize(
    spec: ObjectSpec,
    alpha_m: float | None = None,
    max_particles: int = DEFAULT_MAX_PARTICLES,
    particle_mass_kg: float = DEFAULT_PARTICLE_MASS_KG,
    min_layers: int = DEFAULT_MIN_LAYERS,
    min_particles: int = DEFAULT_MIN_PARTICLES,
    spring_sets: tuple[str, ...] = SPRING_SETS,
    max_dropped_fraction: float = DEFAULT_MAX_DROPPED_FRACTION,
) -> Lattice:
    """Discretize ``spec`` into a :class:`Lattice` (see the module docstring for alpha).

    Lattice points the springs cannot hold rigidly (``envs/model/lattice_rigidity.py``) are left
    out and recorded in ``dropped_points`` / ``dropped_reasons``; this needs the structural,
    shear and body-diagonal sets. With alpha from density, alpha is refined while more than
    ``max_dropped_fraction`` of the points would be left out, or the lattice falls apart.
    """
    if max_particles < 8:
        raise ValueError(f"max_particles={max_particles!r} must be at least 8")
    if min_particles < 2:
        raise ValueError(f"min_particles={min_particles!r} must be at least 2")
    if min_layers < 2:
        raise ValueError(f"min_layers={min_layers!r} must be at least 2")
    check_range("max_dropped_fraction", max_dropped_fraction, _DROPPED_FRACTION_RANGE)
    unknown = set(spring_sets) - set(SPRING_SETS)
    if unknown or not spring_sets:
        raise ValueError(f"spring_sets={spring_sets!r}: choose from {SPRING_SETS}")
    if alpha_m is None:
        alpha_m = spec.lattice_spacing_m
    if spec.stiffness_mode != "paper":  # bending struts have no cell (materials.py)
        spring_sets = tuple(s for s in spring_sets if s != "bending")
    if alpha_m is not None:
        alpha_m = _whole_cells(spec, alpha_m, round)
        if not (isinstance(alpha_m, (int, float)) and math.isfinite(alpha_m) and alpha_m > 0):
            raise ValueError(f"alpha_m={alpha_m!r} must be a positive finite length in metres")
        budget.refuse_grid(spec.shape, spec.size_m, alpha_m, spec.volume_m3(), max_particles)
        pts, idx = _grid_points(spec, alpha_m)
        if len(pts) > max_particles:
            raise ValueError(
                f"alpha_m={alpha_m:g} gives {len(pts)} particles, above max_particles="
                f"{max_particles}; use a larger alpha_m or raise max_particles"
            )
        g = _held(pts, idx, spring_sets)
    else:
        if not (math.isfinite(particle_mass_kg) and particle_mass_kg > 0):
            raise ValueError(f"particle_mass_kg={particle_mass_kg!r} must be positive and finite")
        alpha_m = _whole_cells(spec, budget.coarsen_to_fit(
            spec.size_m, _default_alpha(spec, particle_mass_kg, min_layers), max_particles),
            round)
        far = budget.COUNT_ONLY_FACTOR * max_particles
        g = _held(*_grid_points(spec, alpha_m), spring_sets, far)
        # Curved shapes can lose their outer layers to the inside test, thin features their
        # rigidity: refine until every axis keeps min_layers (the squeeze axis needs
        # particles between its two faces) and the lattice holds together.
        while not _enough(g, min_layers, min_particles, max_dropped_fraction,
                          spec.stiffness_mode != "paper") and (
            len(g.pts) + len(g.dropped_reasons) <= max_particles
        ) and budget.fits(spec.size_m, alpha_m * _LAYER_SHRINK, max_particles):
            alpha_m = _whole_cells(spec, alpha_m * _LAYER_SHRINK, math.ceil)
            g = _held(*_grid_points(spec, alpha_m), spring_sets, far)
        while len(g.pts) > max_particles:
            alpha_m = _whole_cells(spec, alpha_m * max(
                (len(g.pts) / max_particles) ** (1.0 / 3.0), _BUDGET_GROWTH), math.floor)
            g = _held(*_grid_points(spec, alpha_m), spring_sets, far)
        if _layers(g.idx) < min_layers or len(g.pts) < min(min_particles, max_particles):
            raise ValueError(
                f"a {spec.shape} of size {spec.size_m} needs more than max_particles="
                f"{max_particles} particles for {min_layers} layers along every axis"
                f" ({budget.layers_note(spec, min_layers)}); raise max_particles or lower"
                " min_layers"
            )
    return _build(spec, alpha_m, g)


def _default_alpha(spec: ObjectSpec, particle_mass_kg: float, min_layers: int) -> float:
    """The paper's density rule; in the material and target modes ``MATERIAL_CELLS_ACROSS``
    cells across x, so that the lattice, and with it every stiffness, is the same at any
    mass (the particle mass is mass / N in every mode)."""
    if spec.stiffness_mode == "paper":
        return budget.density_alpha(spec, particle_mass_kg, min_layers)
    alpha = min(spec.size_m[0] / MATERIAL_CELLS_ACROSS, min(spec.size_m) / (min_layers - 1))
    if spec.regions:  # an even count of cells across x, as MATERIAL_CELLS_ACROSS
        fine = regions.finest_feature_m(spec) / REGION_CELLS_ACROSS
        alpha = min(alpha, spec.size_m[0] / (2 * math.ceil(spec.size_m[0] / (2 * fine))))
    return alpha


def _whole_cells(spec: ObjectSpec, alpha_m: float, rounding) -> float:
    """``alpha_m`` in the paper mode; in the material and target modes the spacing nearest
    to it (``rounding`` the cell count: ``round``, or ``math.ceil`` / ``math.floor`` for a
    finer / coarser one) at which the x extent holds whole cells (``materials.py``)."""
    if spec.stiffness_mode == "paper":
        return alpha_m
    width = spec.size_m[0]
    return width / max(int(rounding(width / alpha_m * (1 - budget.BOUNDARY_TOL))), 1)


def _build(spec: ObjectSpec, alpha_m: float, g: _Grid) -> Lattice:
    if len(g.pts) < 2:
        raise ValueError(
            f"alpha_m={alpha_m:g} leaves {len(g.pts)} particle(s) inside a {spec.shape} of size"
            f" {spec.size_m}" + (f" held rigidly ({len(g.dropped_reasons)} more are not)" if
                                 g.dropped_reasons else "") + "; use a smaller alpha_m"
        )
    if not g.connected:
        _check_connected(len(g.pts), g.springs, alpha_m, spec)
    idx = g.idx - g.idx.min(axis=0)
    centre = (g.pts.min(axis=0) + g.pts.max(axis=0)) / 2.0
    shift = np.array([-centre[0], -centre[1], -g.pts[:, 2].min()])
    pts = g.pts + shift
    lookup = _lookup_grid(idx)
    rest = np.linalg.norm(pts[g.springs[:, 1]] - pts[g.springs[:, 0]], axis=1)
    minus = _shifted(lookup, idx, (-1, 0, 0)) < 0
    plus = lookup[tuple((idx + (1, 0, 0)).T)] < 0
    lattice = Lattice(
        points=pts,
        grid_index=idx,
        springs=g.springs,
        rest_lengths=rest,
        spring_set=g.sets,
        alpha_m=float(alpha_m),
        particle_mass_kg=spec.mass_kg / len(pts),
        spring_stiffness_n_per_m=spec.spring_stiffness_n_per_m or 1.0,
        spring_damping_n_s_per_m=spec.spring_damping_n_s_per_m,
        faces_minus_x=minus,
        faces_plus_x=plus,
        spec=spec,
        dropped_points=g.dropped_pts + shift,
        dropped_reasons=g.dropped_reasons,
    )
    if spec.stiffness_mode == "paper":
        return lattice
    masses = None
    if spec.regions:
        k, mu, masses, modulus = regions.lattice_constants(lattice, g.pts, SPRING_SETS)
    else:
        c = spring_constants(lattice, SPRING_SETS)
        k, mu, modulus = c.stiffness_n_per_m, c.damping_n_s_per_m, c.modulus_pa
    stiffest = int(np.argmax(k))
    return replace(lattice, spring_k_n_per_m=k, spring_mu_n_s_per_m=mu, modulus_pa=modulus,
                   spring_stiffness_n_per_m=float(k[stiffest]),
                   spring_damping_n_s_per_m=float(mu[stiffest]), particle_masses_kg=masses)


def _shifted(lookup: np.ndarray, idx: np.ndarray, off: tuple[int, int, int]) -> np.ndarray:
    """Particle ids at ``idx + off`` or -1, for offsets that may step below index 0."""
    target = idx + np.asarray(off)
    valid = np.all(target >= 0, axis=1)
    out = -np.ones(len(idx), dtype=np.int64)
    out[valid] = lookup[tuple(target[valid].T)]
    return out


def _components(n: int, springs: np.ndarray) -> int:
    graph = coo_matrix((np.ones(len(springs)), (springs[:, 0], springs[:, 1])), shape=(n, n))
    return int(connected_components(graph, directed=False)[0])


def _check_connected(n: int, springs: np.ndarray, alpha_m: float, spec: ObjectSpec) -> None:
    count = _components(n, springs)
    if count != 1:
        raise ValueError(
            f"alpha_m={alpha_m:g} splits the {spec.shape} into {count} disconnected parts;"
            " use a smaller alpha_m"
        )
