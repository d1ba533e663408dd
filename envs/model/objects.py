"""The object model: what a deformable object *is* before it is discretized.

An :class:`ObjectSpec` holds the physical parameters the paper's method needs (shape and
size, mass, how stiff and how damped it is, the palm–object friction and the strain at
which the object counts as crushed). An :class:`ObjectFamily` draws specs from ranges read
from YAML in ``configs/objects/``.

Stiffness is given in exactly one of three ways (``ObjectSpec.stiffness_mode``; what each
does to the lattice's springs is in ``envs/model/materials.py``):

| field | mode | what it is |
|---|---|---|
| ``spring_stiffness_n_per_m`` | paper | k of every lattice spring (the paper's model) |
| ``youngs_modulus_pa`` (+ ``poisson_ratio``) | material | a material, as a lab measures it |
| ``target_deformability_n_per_m`` | target | the object's D between flat palms, measured |

Damping likewise: ``spring_damping_n_s_per_m`` (paper mode), or ``retardation_time_s`` /
``target_damping_n_s_per_m`` (the other two). ``lattice_spacing_m`` sets the resolution,
a numerical setting, instead of the density rule. In the material mode, ``regions`` lists
parts of their own material (``envs/model/generic/regions.py``); in any mode the springs may
stiffen and yield (``envs/model/generic/spring_laws.py``).

Axes, shared by every module: the palms squeeze along x, the lift raises along z, and the
long axis of cylinders and capsules lies along y (perpendicular to both).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np

from softgrasp.envs.model import meshes
from softgrasp.envs.model.generic import regions as object_regions
from softgrasp.envs.model.generic import spring_laws
from softgrasp.envs.model.generic.regions import Region
from softgrasp.envs.model.materials import (
    DEFAULT_POISSON,
    MODULUS_RATIO_SPAN,
    REPRESENTABLE_POISSON,
)
from softgrasp.envs.util.validation import NON_NEGATIVE, POSITIVE, Bounds, check_range

SHAPES = ("box", "sphere", "ellipsoid", "cylinder", "capsule", "mesh")
# The experiment configs and object families ship inside the package (softgrasp.configs).
CONFIG_DIR = Path(str(files("softgrasp.configs")))
OBJECTS_DIR = CONFIG_DIR / "objects"

_FRICTION_RANGE = Bounds(0.0, 2.0, False, True)
_STRAIN_LIMIT_RANGE = Bounds(0.0, 0.5, False, True)
# Shapes whose extents are tied: the symmetric axes must agree to this relative tolerance.
_EXTENT_RTOL = 1e-9
# What a graspable object between two palms can be (water is 1000 kg/m3, osmium 22,600; a
# sesame seed is a few mm, the rig's palms open to well under a metre). ``allow_implausible``
# lifts both for the unusual; the lattice budget still bounds what is built.
PLAUSIBLE_DENSITY = Bounds(1.0, 20_000.0)
PLAUSIBLE_EXTENT = Bounds(0.005, 0.5)
# From a soft gel (about 1 kPa) to hard wood and plastics (about 10 GPa).
PLAUSIBLE_MODULUS = Bounds(1e3, 1e10)
STIFFNESS_FIELDS = ("spring_stiffness_n_per_m", "youngs_modulus_pa",
                    "target_deformability_n_per_m")
_MODE_OF = dict(zip(STIFFNESS_FIELDS, ("paper", "material", "target"), strict=True))
MATERIAL_DAMPING_FIELDS = ("retardation_time_s", "target_damping_n_s_per_m")
# Optional fields written out (and hashed) only when set, so that a paper-mode spec keeps
# the content hash (and label cache key) it had before they existed.
_OPTIONAL_FIELDS = ("spring_stiffness_n_per_m", "youngs_modulus_pa", "poisson_ratio",
                    "target_deformability_n_per_m", *MATERIAL_DAMPING_FIELDS,
                    "lattice_spacing_m", "regions", "modulus_ratios", *spring_laws.FIELDS)


@dataclass(frozen=True)
class ObjectSpec:
    """One deformable object, in SI units.

    ``size_m`` is the full extent along (x, y, z): a sphere has all three equal to its
    diameter; a cylinder or capsule has x = z = its diameter and y = its length (a capsule's
    length includes both caps). A mesh is scaled per axis to ``size_m``.
    """

    shape: str
    size_m: tuple[float, float, float]
    mass_kg: float
    spring_stiffness_n_per_m: float | None = None
    """Paper mode: k of every lattice spring, N/m."""
    spring_damping_n_s_per_m: float = 0.0
    """Paper mode: mu of every lattice spring's damper, N s/m."""
    friction: float = 0.5
    strain_limit: float = 0.15
    mesh_path: str | None = None
    allow_implausible: bool = False
    """Accept a density outside ``PLAUSIBLE_DENSITY`` (kg/m3) or an extent outside
    ``PLAUSIBLE_EXTENT`` (m). Written out only when True, so it changes no content hash."""
    youngs_modulus_pa: float | None = None
    """Material mode: Young's modulus E, Pa."""
    poisson_ratio: float | None = None
    """Material and target modes: nu in ``REPRESENTABLE_POISSON`` (None: 1/4, the one nu a
    lattice of central springs represents isotropically; ``materials.py``)."""
    target_deformability_n_per_m: float | None = None
    """Target mode: the object's measured D between two flat palms, N/m."""
    retardation_time_s: float | None = None
    """Material and target modes: Kelvin-Voigt viscosity over modulus, s (each spring's
    damper is this times its stiffness)."""
    target_damping_n_s_per_m: float | None = None
    """Material and target modes: the object's damping between the palms, N s/m."""
    lattice_spacing_m: float | None = None
    """The lattice spacing alpha, m, instead of the density rule's (a numerical setting; in
    the material and target modes it is rounded so that x spans whole cells)."""
    regions: tuple[Region, ...] | None = None
    """Material mode: parts of their own material, modulus and density (a core, a shell, a
    layer: ``envs/model/generic/regions.py``); None for a homogeneous object."""
    modulus_ratios: tuple[float, float, float] | None = None
    """Material and target modes: Young's modulus along x, y, z over ``youngs_modulus_pa``
    (the target's E); the shear moduli follow the softest axis (``materials.py``)."""
    stiffening_strain: float | None = None
    """Compressive spring strain past which a spring stiffens (``spring_laws.py``)."""
    stiffening_ratio: float | None = None
    """How much stiffer a spring is past ``stiffening_strain``."""
    yield_strain: float | None = None
    """Elastic spring strain past which a spring's rest length moves for good."""

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ValueError(f"shape={self.shape!r} is unknown; allowed shapes: {SHAPES}")
        size = tuple(self.size_m) if isinstance(self.size_m, (list, tuple, np.ndarray)) else None
        if size is None or len(size) != 3:
            raise ValueError(f"size_m={self.size_m!r} must be three extents (x, y, z) in metres")
        for axis, extent in zip("xyz", size, strict=True):
            check_range(f"size_m[{axis}]", extent, POSITIVE)
        object.__setattr__(self, "size_m", tuple(float(s) for s in size))
        check_range("mass_kg", self.mass_kg, POSITIVE)
        self._check_stiffness()
        object.__setattr__(self, "regions", object_regions.parse_regions(self.regions))
        if self.regions:
            object_regions.check_spec(self)
        spring_laws.check_spec(self)
        self._check_ratios()
        check_range("spring_damping_n_s_per_m", self.spring_damping_n_s_per_m, NON_NEGATIVE)
        check_range("friction", self.friction, _FRICTION_RANGE)
        check_range("strain_limit", self.strain_limit, _STRAIN_LIMIT_RANGE)
        self._check_extents()
        if self.shape == "mesh":
            if not self.mesh_path:
                raise ValueError("mesh_path=None: shape='mesh' needs a path to a mesh file")
            meshes.check_closed(self.mesh_path)
        elif self.mesh_path is not None:
            raise ValueError(f"mesh_path={self.mesh_path!r} is only allowed with shape='mesh'")
        if not isinstance(self.allow_implausible, bool):
            raise ValueError(f"allow_implausible={self.allow_implausible!r} must be true or false")

    def _check_stiffness(self) -> None:
        given = [f for f in STIFFNESS_FIELDS if getattr(self, f) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of {', '.join(STIFFNESS_FIELDS)} (got"
                             f" {given or 'none'})")
        check_range(given[0], getattr(self, given[0]), POSITIVE)
        damping = [f for f in MATERIAL_DAMPING_FIELDS if getattr(self, f) is not None]
        for name in damping:
            check_range(name, getattr(self, name), NON_NEGATIVE)
        if self.stiffness_mode == "paper":
            extra = damping + (["poisson_ratio"] if self.poisson_ratio is not None else [])
            if extra:
                raise ValueError(f"{extra[0]}={getattr(self, extra[0])!r} needs"
                                 " youngs_modulus_pa or target_deformability_n_per_m; with"
                                 " spring_stiffness_n_per_m use spring_damping_n_s_per_m")
        else:
            if self.spring_damping_n_s_per_m != 0.0:
                raise ValueError(f"spring_damping_n_s_per_m={self.spring_damping_n_s_per_m!r}"
                                 " is the paper mode's; with a material or target stiffness"
                                 f" use one of {MATERIAL_DAMPING_FIELDS}")
            if len(damping) > 1:
                raise ValueError(f"give at most one of {MATERIAL_DAMPING_FIELDS}")
            if self.poisson_ratio is not None:
                check_range("poisson_ratio", self.poisson_ratio, REPRESENTABLE_POISSON)
        if self.lattice_spacing_m is not None:
            check_range("lattice_spacing_m", self.lattice_spacing_m, POSITIVE)

    def _check_ratios(self) -> None:
        ratios = self.modulus_ratios
        if ratios is None:
            return
        if self.stiffness_mode == "paper":
            raise ValueError(f"modulus_ratios={ratios!r} need youngs_modulus_pa or"
                             " target_deformability_n_per_m")
        if isinstance(ratios, (str, bytes)) or len(tuple(ratios)) != 3:
            raise ValueError(f"modulus_ratios={ratios!r} must be three ratios (x, y, z)")
        for axis, r in zip("xyz", ratios, strict=True):
            check_range(f"modulus_ratios[{axis}]", r, POSITIVE)
        ratios = tuple(float(r) for r in ratios)
        if max(ratios) / min(ratios) > MODULUS_RATIO_SPAN:
            raise ValueError(f"modulus_ratios={ratios!r} span {max(ratios) / min(ratios):.3g}x;"
                             f" allowed: at most {MODULUS_RATIO_SPAN:g}x")
        object.__setattr__(self, "modulus_ratios", ratios)

    @property
    def stiffness_mode(self) -> str:
        """``"paper"``, ``"material"`` or ``"target"`` (the module docstring's table)."""
        return next(_MODE_OF[f] for f in STIFFNESS_FIELDS if getattr(self, f) is not None)

    def stiffness_text(self) -> str:
        """How stiff the spec says it is, for tables: "k 500 N/m", "E 200 kPa", "D 12000 N/m"."""
        if self.stiffness_mode == "paper":
            return f"k {self.spring_stiffness_n_per_m:.0f} N/m"
        if self.stiffness_mode == "material":
            return f"E {self.youngs_modulus_pa / 1e3:.0f} kPa"
        return f"D {self.target_deformability_n_per_m:.0f} N/m"

    @property
    def poisson(self) -> float:
        """nu of the material and target modes (``DEFAULT_POISSON`` when not given)."""
        return DEFAULT_POISSON if self.poisson_ratio is None else float(self.poisson_ratio)

    def check_plausible(self) -> ObjectSpec:
        """This spec, or ``ValueError`` when its density or an extent is implausible (see
        ``PLAUSIBLE_DENSITY`` and ``PLAUSIBLE_EXTENT``) and ``allow_implausible`` is False.
        Every spec read (``from_dict``: objects files, caches) or drawn from a family is
        checked; the constructor is the programmatic API and leaves it to its caller."""
        if self.allow_implausible:
            return self
        override = "; set allow_implausible=True to use it anyway"
        for axis, extent in zip("xyz", self.size_m, strict=True):
            if not PLAUSIBLE_EXTENT.low <= extent <= PLAUSIBLE_EXTENT.high:
                raise ValueError(f"size_m[{axis}]={extent!r} m is outside the plausible range"
                                 f" {PLAUSIBLE_EXTENT.text()} m{override}")
        rho = self.density_kg_per_m3()
        if not PLAUSIBLE_DENSITY.low <= rho <= PLAUSIBLE_DENSITY.high:
            raise ValueError(f"density {rho:.4g} kg/m3 (mass_kg={self.mass_kg!r} over"
                             f" {self.volume_m3():.4g} m3) is outside the plausible range"
                             f" {PLAUSIBLE_DENSITY.text()} kg/m3{override}")
        e = self.youngs_modulus_pa
        if e is not None and not PLAUSIBLE_MODULUS.low <= e <= PLAUSIBLE_MODULUS.high:
            raise ValueError(f"youngs_modulus_pa={e!r} is outside the plausible range"
                             f" {PLAUSIBLE_MODULUS.text()} Pa{override}")
        return self

    def _check_extents(self) -> None:
        x, y, z = self.size_m
        tied = {"sphere": (x, y, z), "cylinder": (x, z), "capsule": (x, z)}.get(self.shape)
        if tied and not np.allclose(tied, tied[0], rtol=_EXTENT_RTOL, atol=0.0):
            axes = "x, y, z" if self.shape == "sphere" else "x and z"
            raise ValueError(
                f"size_m={self.size_m!r}: a {self.shape} needs equal extents along {axes}"
            )
        if self.shape == "capsule" and y < x:
            raise ValueError(
                f"size_m={self.size_m!r}: a capsule's length y must be at least its diameter x"
            )

    # -- geometry -------------------------------------------------------------------------
    @property
    def half_extents_m(self) -> np.ndarray:
        return 0.5 * np.asarray(self.size_m)

    def mesh(self):
        """The mesh of a ``shape='mesh'`` spec, scaled to ``size_m`` and centred at 0."""
        import trimesh

        raw = meshes.load(str(self.mesh_path))
        mesh = raw.copy()
        lo, hi = mesh.bounds
        mesh.apply_translation(-(lo + hi) / 2.0)
        mesh.apply_transform(np.diag([*(np.asarray(self.size_m) / (hi - lo)), 1.0]))
        return trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)

    def volume_m3(self) -> float:
        x, y, z = self.size_m
        r = x / 2.0
        if self.shape == "box":
            return x * y * z
        if self.shape in ("sphere", "ellipsoid"):
            return math.pi / 6.0 * x * y * z
        if self.shape == "cylinder":
            return math.pi * r * r * y
        if self.shape == "capsule":
            return math.pi * r * r * (y - 2 * r) + 4.0 / 3.0 * math.pi * r**3
        fill = meshes.union_fill(str(self.mesh_path))
        return float(abs(self.mesh().volume)) if fill is None else fill * x * y * z

    def density_kg_per_m3(self) -> float:
        return self.mass_kg / self.volume_m3()

    def contains(self, points: np.ndarray, tol_m: float = 0.0) -> np.ndarray:
        """Inside test for points (N, 3) in the object's centred frame; boundary counts."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        h = self.half_extents_m + tol_m
        if self.shape == "box":
            return np.all(np.abs(p) <= h, axis=1)
        if self.shape in ("sphere", "ellipsoid"):
            return np.sum((p / h) ** 2, axis=1) <= 1.0
        if self.shape == "cylinder":
            radial = (p[:, 0] / h[0]) ** 2 + (p[:, 2] / h[2]) ** 2
            return (radial <= 1.0) & (np.abs(p[:, 1]) <= h[1])
        if self.shape == "capsule":
            r = h[0]
            core = max(h[1] - r, 0.0)
            dy = np.clip(np.abs(p[:, 1]) - core, 0.0, None)
            return p[:, 0] ** 2 + p[:, 2] ** 2 + dy**2 <= r * r
        return meshes.contains(self.mesh(), p)

    # -- identity -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["size_m"] = list(self.size_m)
        if not self.allow_implausible:
            del d["allow_implausible"]
        if self.regions:
            d["regions"] = [r.to_dict() for r in self.regions]
        if self.modulus_ratios is not None:
            d["modulus_ratios"] = list(self.modulus_ratios)
        for name in _OPTIONAL_FIELDS:
            if d[name] is None:
                del d[name]
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ObjectSpec:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown ObjectSpec field(s) {unknown}; allowed: {sorted(names)}")
        values = dict(data)
        if "size_m" in values and isinstance(values["size_m"], list):
            values["size_m"] = tuple(values["size_m"])
        return cls(**values).check_plausible()

    def content_hash(self) -> str:
        """A stable hex digest of every field (and the mesh file's bytes, not its path)."""
        payload = self.to_dict()
        if self.mesh_path is not None:
            payload["mesh_path"] = hashlib.sha256(Path(self.mesh_path).read_bytes()).hexdigest()
        text = json.dumps(payload, sort_keys=True, separators=(",", ":"), default=repr)
        return hashlib.sha256(text.encode()).hexdigest()[:16]
