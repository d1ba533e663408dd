"""Heterogeneous objects: regions of their own material inside one object.

An :class:`~softgrasp.envs.model.objects.ObjectSpec` in the material mode is one material
(its ``youngs_modulus_pa``, ``retardation_time_s`` and the density its mass gives). Its
``regions`` list parts that are made of something else, each a :class:`Region`:

| kind | where it is | its size |
|---|---|---|
| ``core`` | the object's shape, shrunk about its centre + ``offset_m`` | ``fraction`` of it |
| ``shell`` | everything outside such a core | ``thickness_fraction`` of each half-extent |
| ``layer`` | a slab across ``axis``, from its - face | ``from_fraction``-``to_fraction`` of it |

A region's material is a ``youngs_modulus_pa`` or ``rigid: true`` (an inclusion such as a
stone), an optional ``retardation_time_s`` (default: the object's) and an optional
``density_kg_per_m3`` (default: the object's). Later regions overwrite earlier ones where
they overlap. Every region shares the object's Poisson ratio: the lattice's spring set fixes
the split between its axis and diagonal springs by nu (``materials.py``).

**Springs.** Each lattice cell is made of the material at its centre, and a spring's
constant sums its cells' shares (``materials.cell_weights``), as an element-wise modulus
does in finite elements: a slab layered across the squeeze axis is its layers' springs in
series, 1/D = sum 1/D_i. A region's boundary is resolved to whole cells, so the default
spacing gives the thinnest region two cells (``finest_feature_m``).

**Rigid.** A particle lattice integrated explicitly has no rigid parts: its step shrinks
with the stiffest spring. A rigid region is ``RIGID_MODULUS_RATIO`` times as stiff as the
stiffest other material of the object, which bounds the step's cost (sqrt(20), 4.5x more
steps) at a D a little below a truly rigid one's (docs/generic_objects.md).

**Mass.** Where no region names a density, every particle weighs mass / N, the paper's
rule. Where one does, a particle weighs the density times the part of its lattice cell that
lies in the object (a face particle half a cell, a corner an eighth); the object's own
density is what remains of ``mass_kg`` once the regions that name a density have theirs,
so the total mass is always ``mass_kg`` and a dense off-centre core moves the centre of mass.
A region may not take more than the whole mass.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from softgrasp.envs.model.materials import material_constants
from softgrasp.envs.util.validation import (
    FRACTION,
    NON_NEGATIVE,
    POSITIVE,
    Bounds,
    check_bool,
    check_choice,
    check_range,
    settings_from_dict,
)

if TYPE_CHECKING:  # types only: objects.py imports this module, lattice.py calls it
    from softgrasp.envs.model.lattice import Lattice
    from softgrasp.envs.model.objects import ObjectSpec

KINDS = ("core", "shell", "layer")
AXES = ("x", "y", "z")
RIGID_MODULUS_RATIO = 20.0
_UNIT = Bounds(0.0, 1.0)
# Lattice points sit on region boundaries by construction (a layer at half the extent):
# a relative tolerance decides them the same way on every machine.
_BOUNDARY_TOL = 1e-9
# Density samples per axis in each particle's cell (particle_masses_kg).
_CELL_SAMPLES = 4
_SIZE_FIELDS = {"core": ("fraction", "offset_m"), "shell": ("thickness_fraction",),
                "layer": ("axis", "from_fraction", "to_fraction")}


@dataclass(frozen=True)
class Region:
    """One part of an object made of its own material (the module docstring's table)."""

    kind: str
    name: str = ""
    fraction: float | None = None
    """core: its extents over the object's, in (0, 1)."""
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """core: its centre's offset from the object's centre, m."""
    thickness_fraction: float | None = None
    """shell: its wall over the object's half-extent along each axis, in (0, 1)."""
    axis: str | None = None
    """layer: the axis the layer is stacked along."""
    from_fraction: float | None = None
    """layer: where it starts along ``axis``, as a fraction of the extent from the - face."""
    to_fraction: float | None = None
    """layer: where it ends, likewise (greater than ``from_fraction``)."""
    youngs_modulus_pa: float | None = None
    rigid: bool = False
    retardation_time_s: float | None = None
    density_kg_per_m3: float | None = None

    def __post_init__(self) -> None:
        where = f"region {self.name or self.kind!r}"
        check_choice(f"{where}: kind", self.kind, KINDS)
        for kind, names in _SIZE_FIELDS.items():
            for name in names:
                value = getattr(self, name)
                unset = value is None or (name == "offset_m" and not any(value))
                if kind != self.kind and not unset:
                    raise ValueError(f"{where}: {name}={value!r} belongs to a {kind} region,"
                                     f" not a {self.kind}; a {self.kind} takes"
                                     f" {', '.join(_SIZE_FIELDS[self.kind])}")
        if self.kind == "core":
            check_range(f"{where}: fraction", self.fraction, FRACTION)
            offset = tuple(float(v) for v in self.offset_m)
            if len(offset) != 3:
                raise ValueError(f"{where}: offset_m={self.offset_m!r} must be three lengths"
                                 " (x, y, z) in m")
            object.__setattr__(self, "offset_m", offset)
        elif self.kind == "shell":
            check_range(f"{where}: thickness_fraction", self.thickness_fraction, FRACTION)
        else:
            check_choice(f"{where}: axis", self.axis, AXES)
            check_range(f"{where}: from_fraction", self.from_fraction, _UNIT)
            check_range(f"{where}: to_fraction", self.to_fraction,
                        Bounds(float(self.from_fraction), 1.0, False, True))
        check_bool(f"{where}: rigid", self.rigid)
        if (self.youngs_modulus_pa is None) == (not self.rigid):
            raise ValueError(f"{where}: give exactly one of youngs_modulus_pa and rigid: true"
                             f" (got youngs_modulus_pa={self.youngs_modulus_pa!r},"
                             f" rigid={self.rigid!r})")
        if self.youngs_modulus_pa is not None:
            check_range(f"{where}: youngs_modulus_pa", self.youngs_modulus_pa, POSITIVE)
        if self.retardation_time_s is not None:
            check_range(f"{where}: retardation_time_s", self.retardation_time_s, NON_NEGATIVE)
        if self.density_kg_per_m3 is not None:
            check_range(f"{where}: density_kg_per_m3", self.density_kg_per_m3, POSITIVE)

    def contains(self, spec: ObjectSpec, points_m: np.ndarray) -> np.ndarray:
        """(N,) whether each point (N, 3), in the object's centred frame, is strictly in the
        region (a point on its boundary is not)."""
        p = np.atleast_2d(np.asarray(points_m, dtype=float))
        h = spec.half_extents_m
        if self.kind == "layer":
            a = AXES.index(self.axis)
            u = (p[:, a] + h[a]) / (2.0 * h[a])
            top = u < self.to_fraction - _BOUNDARY_TOL if self.to_fraction < 1.0 else True
            bottom = u > self.from_fraction + _BOUNDARY_TOL if self.from_fraction > 0.0 else True
            return np.asarray(bottom & top, dtype=bool) & np.ones(len(p), dtype=bool)
        scale = self.fraction if self.kind == "core" else 1.0 - self.thickness_fraction
        offset = np.asarray(self.offset_m if self.kind == "core" else (0.0, 0.0, 0.0))
        tol = _BOUNDARY_TOL * float(h.max())
        if self.kind == "core":
            return spec.contains((p - offset) / scale, tol_m=-tol)
        return ~spec.contains(p / scale, tol_m=tol)

    def to_dict(self) -> dict[str, Any]:
        """The fields that differ from their defaults (the YAML form)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value != f.default:
                out[f.name] = list(value) if isinstance(value, tuple) else value
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Region:
        if not isinstance(data, Mapping):
            raise ValueError(f"a region must be a mapping of its fields (got {data!r})")
        return settings_from_dict(cls, data)


def parse_regions(raw: Any) -> tuple[Region, ...] | None:
    """A spec's ``regions`` as a tuple of :class:`Region` (None or empty: none)."""
    if raw is None:
        return None
    if isinstance(raw, (str, Mapping)) or not isinstance(raw, Sequence):
        raise ValueError(f"regions={raw!r} must be a list of regions")
    out = tuple(r if isinstance(r, Region) else Region.from_dict(r) for r in raw)
    return out or None


def check_spec(spec: ObjectSpec) -> None:
    """Refuse regions on an object they cannot describe."""
    if spec.stiffness_mode != "material":
        raise ValueError(f"regions need the object's own material (youngs_modulus_pa); this"
                         f" object is in the {spec.stiffness_mode} mode")
    if spec.target_damping_n_s_per_m is not None:
        raise ValueError("regions take their damping as retardation_time_s (the object's and"
                         " each region's), not target_damping_n_s_per_m")


def region_index(spec: ObjectSpec, points_m: np.ndarray) -> np.ndarray:
    """(N,) the region each point (object's centred frame) is in: -1 the object's own
    material, else the index into ``spec.regions`` (later regions win)."""
    out = np.full(len(points_m), -1)
    for r, region in enumerate(spec.regions or ()):
        out[region.contains(spec, points_m)] = r
    return out


def moduli_pa(spec: ObjectSpec) -> np.ndarray:
    """(R + 1,) modulus of each region, then of the object's own material (index -1)."""
    own = float(spec.youngs_modulus_pa)
    soft = [own] + [r.youngs_modulus_pa for r in spec.regions or () if not r.rigid]
    rigid = RIGID_MODULUS_RATIO * max(soft)
    return np.array([rigid if r.rigid else r.youngs_modulus_pa for r in spec.regions or ()]
                    + [own], dtype=float)


def retardation_times_s(spec: ObjectSpec) -> np.ndarray:
    """(R + 1,) retardation time of each region, then the object's own."""
    own = 0.0 if spec.retardation_time_s is None else float(spec.retardation_time_s)
    return np.array([own if r.retardation_time_s is None else r.retardation_time_s
                     for r in spec.regions or ()] + [own], dtype=float)


def particle_masses_kg(spec: ObjectSpec, points_m: np.ndarray, alpha_m: float
                       ) -> np.ndarray | None:
    """(N,) mass of each particle, or None where no region names a density (every particle
    then weighs mass_kg / N, the paper's rule). Else a particle weighs the density times
    the volume of its lattice cell (the cube of side ``alpha_m`` about it) inside the
    object, both sampled ``_CELL_SAMPLES`` per axis, so that a particle on a region's
    boundary takes both sides' shares; the object's own density takes what the regions'
    densities leave of ``mass_kg``."""
    if all(r.density_kg_per_m3 is None for r in spec.regions or ()):
        return None
    n = len(points_m)
    offsets = (np.arange(_CELL_SAMPLES) + 0.5) / _CELL_SAMPLES - 0.5
    grid = np.stack(np.meshgrid(offsets, offsets, offsets, indexing="ij"), -1).reshape(-1, 3)
    samples = (points_m[:, None, :] + alpha_m * grid[None]).reshape(-1, 3)
    inside = spec.contains(samples).reshape(n, -1)
    where = region_index(spec, samples).reshape(n, -1)
    sample_m3 = alpha_m**3 / grid.shape[0]
    named = np.zeros(n)  # kg of the named densities in each cell
    own = np.zeros(n)  # m3 of each cell in the object's own material
    for r in range(-1, len(spec.regions)):
        rho = None if r < 0 else spec.regions[r].density_kg_per_m3
        volume = ((where == r) & inside).sum(axis=1) * sample_m3
        if rho is None:
            own += volume
        else:
            named += rho * volume
    # The cells' volume is the lattice's reading of the object's: scale it to the latter.
    scale = spec.volume_m3() / (float(inside.sum()) * sample_m3)
    named, own = named * scale, own * scale
    taken = float(named.sum())
    if own.sum() == 0.0:
        raise ValueError("every particle lies in a region with a density_kg_per_m3: leave"
                         " one out, so that mass_kg sets the rest")
    if taken >= spec.mass_kg:
        raise ValueError(f"the regions' densities take {taken:.4g} kg of mass_kg="
                         f"{spec.mass_kg!r}: the object's own material needs some (lower a"
                         " density_kg_per_m3 or raise mass_kg)")
    masses = named + own * (spec.mass_kg - taken) / float(own.sum())
    if np.any(masses <= 0.0):
        raise ValueError("a particle's cell lies outside the object: refine lattice_spacing_m")
    return masses * (spec.mass_kg / masses.sum())


def finest_feature_m(spec: ObjectSpec) -> float:
    """The thinnest region's size, m, for the lattice's default spacing to give it two cells:
    a core's smallest extent, a layer's thickness, and twice a shell's thinnest wall (one
    cell of wall, the outermost)."""
    h = spec.half_extents_m
    sizes = [float(2.0 * h.min())]
    for region in spec.regions or ():
        if region.kind == "core":
            sizes.append(float(region.fraction * 2.0 * h.min()))
        elif region.kind == "shell":
            sizes.append(float(2.0 * region.thickness_fraction * h.min()))
        else:
            extent = 2.0 * h[AXES.index(region.axis)]
            sizes.append(float((region.to_fraction - region.from_fraction) * extent))
    return min(sizes)


def lattice_constants(lattice: Lattice, points_m: np.ndarray, set_names: tuple[str, ...]
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Each spring's k and mu, each particle's mass, and the modulus the palms meet (the
    stiffest material among the particles they touch first) of a lattice of
    ``lattice.spec``'s regions; ``points_m`` are its particles in the object's centred
    frame, ``set_names`` names ``lattice.spring_set`` (``lattice.SPRING_SETS``)."""
    spec = lattice.spec
    alpha = lattice.alpha_m
    origin = points_m[0] - alpha * lattice.grid_index[0]
    moduli, taus = moduli_pa(spec), retardation_times_s(spec)

    def cell_region(corner: np.ndarray) -> np.ndarray:
        return region_index(spec, origin + alpha * (corner + 0.5))

    def constants(per_region: np.ndarray) -> np.ndarray:
        return material_constants(lattice.grid_index, lattice.springs, lattice.spring_set,
                                  set_names, alpha, spec.volume_m3(), 1.0, spec.poisson,
                                  lambda corner: per_region[cell_region(corner)],
                                  spec.modulus_ratios)

    k = constants(moduli)
    # One retardation time everywhere (the common case) damps every spring alike.
    mu = taus[0] * k if np.all(taus == taus[0]) else constants(moduli * taus)
    faces = lattice.faces_minus_x | lattice.faces_plus_x
    contact = float(moduli[region_index(spec, points_m[faces])].max())
    if spec.modulus_ratios is not None:  # the palms squeeze along x
        contact *= float(spec.modulus_ratios[0])
    return k, mu, particle_masses_kg(spec, points_m, alpha), contact
