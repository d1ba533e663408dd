"""The object model: what a deformable object *is* before it is discretized.

An :class:`ObjectSpec` holds the physical parameters the paper's method needs (shape and
size, mass, the Kelvin spring's stiffness k and damping mu of every lattice spring, the
palm–object friction and the strain at which the object counts as crushed). An
:class:`ObjectFamily` draws specs from ranges read from YAML in ``configs/objects/``.

Axes, shared by every module: the palms squeeze along x, the lift raises along z, and the
long axis of cylinders and capsules lies along y (perpendicular to both).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np

from softgrasp.envs.model import meshes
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
    spring_stiffness_n_per_m: float
    spring_damping_n_s_per_m: float = 0.0
    friction: float = 0.5
    strain_limit: float = 0.15
    mesh_path: str | None = None
    allow_implausible: bool = False
    """Accept a density outside ``PLAUSIBLE_DENSITY`` (kg/m3) or an extent outside
    ``PLAUSIBLE_EXTENT`` (m). Written out only when True, so it changes no content hash."""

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
        check_range("spring_stiffness_n_per_m", self.spring_stiffness_n_per_m, POSITIVE)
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


# -- families ---------------------------------------------------------------------------
_SCALES = ("uniform", "log")
# Fields a family draws, in this order (the order is part of the seeded stream).
_DRAWN_FIELDS = (
    "size_m",
    "length_ratio",
    "mass_kg",
    "spring_stiffness_n_per_m",
    "spring_damping_n_s_per_m",
    "friction",
    "strain_limit",
)


@dataclass(frozen=True)
class Range:
    """A closed interval sampled uniformly or log-uniformly (``low == high`` fixes it)."""

    low: float
    high: float
    scale: str = "uniform"

    def validate(self, name: str) -> None:
        for end in ("low", "high"):
            v = getattr(self, end)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise ValueError(f"{name}.{end}={v!r} must be a finite number")
        if self.low > self.high:
            raise ValueError(f"{name}: low={self.low!r} exceeds high={self.high!r}")
        if self.scale not in _SCALES:
            raise ValueError(f"{name}.scale={self.scale!r} is unknown; allowed: {_SCALES}")
        if self.scale == "log" and self.low <= 0:
            raise ValueError(f"{name}.low={self.low!r} must be > 0 for scale='log'")

    def sample(self, rng: np.random.Generator) -> float:
        u = rng.random()
        if self.scale == "log":
            return float(math.exp(math.log(self.low) + u * (math.log(self.high / self.low))))
        return float(self.low + u * (self.high - self.low))

    @classmethod
    def parse(cls, name: str, raw: Any) -> Range:
        if isinstance(raw, (int, float)) and not isinstance(raw, bool):
            r = cls(float(raw), float(raw))
        elif isinstance(raw, Mapping):
            extra = sorted(set(raw) - {"low", "high", "scale"})
            if extra:
                raise ValueError(f"{name}: unknown key(s) {extra}; allowed: low, high, scale")
            if "low" not in raw or "high" not in raw:
                raise ValueError(f"{name} needs both 'low' and 'high' (got {dict(raw)!r})")
            r = cls(raw["low"], raw["high"], raw.get("scale", "uniform"))
        else:
            raise ValueError(f"{name}={raw!r} must be a number or a mapping low/high/scale")
        r.validate(name)
        return r


@dataclass(frozen=True)
class ObjectFamily:
    """Ranges of object parameters and the shapes to draw from.

    ``size_m`` bounds every extent; a sphere draws one diameter, a cylinder or capsule a
    diameter and a length of ``length_ratio`` diameters, a box or ellipsoid three extents.
    """

    name: str
    shapes: tuple[str, ...]
    size_m: Range
    mass_kg: Range
    spring_stiffness_n_per_m: Range
    spring_damping_n_s_per_m: Range = field(default_factory=lambda: Range(0.0, 0.0))
    friction: Range = field(default_factory=lambda: Range(0.5, 0.5))
    strain_limit: Range = field(default_factory=lambda: Range(0.15, 0.15))
    length_ratio: Range = field(default_factory=lambda: Range(1.0, 2.0))
    mesh_paths: tuple[str, ...] = ()
    nominal_friction: float | None = None
    """The friction documented for the family (what a robot is told): baselines that
    assume a coefficient use it. None: the middle of the ``friction`` range."""
    allow_implausible: bool = False
    """Passed to every spec drawn (``ObjectSpec.allow_implausible``)."""

    def __post_init__(self) -> None:
        if not self.shapes:
            raise ValueError(f"family {self.name!r}: shapes is empty; allowed: {SHAPES}")
        for s in self.shapes:
            if s not in SHAPES:
                raise ValueError(f"family {self.name!r}: shape {s!r} is unknown; allowed {SHAPES}")
        if "mesh" in self.shapes and not self.mesh_paths:
            raise ValueError(f"family {self.name!r}: shape 'mesh' needs mesh_paths")
        if self.nominal_friction is not None:
            check_range(f"family {self.name!r}: nominal_friction", self.nominal_friction,
                        _FRICTION_RANGE)

    @property
    def documented_friction(self) -> float:
        """``nominal_friction``, or the middle of the friction range when none is given."""
        if self.nominal_friction is not None:
            return float(self.nominal_friction)
        return 0.5 * (self.friction.low + self.friction.high)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], base_dir: Path | None = None) -> ObjectFamily:
        allowed = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise ValueError(f"unknown family key(s) {unknown}; allowed: {sorted(allowed)}")
        for required in ("name", "shapes", "size_m", "mass_kg", "spring_stiffness_n_per_m"):
            if required not in data:
                raise ValueError(f"object family is missing the key {required!r}")
        kwargs: dict[str, Any] = {"name": str(data["name"])}
        shapes = data["shapes"]
        if isinstance(shapes, str) or not isinstance(shapes, Sequence):
            raise ValueError(f"shapes={shapes!r} must be a list of shape names")
        kwargs["shapes"] = tuple(shapes)
        for key in _DRAWN_FIELDS:
            if key in data:
                kwargs[key] = Range.parse(key, data[key])
        for key in ("nominal_friction", "allow_implausible"):
            if key in data:
                kwargs[key] = data[key]
        paths = data.get("mesh_paths", ())
        base = base_dir or OBJECTS_DIR
        kwargs["mesh_paths"] = tuple(
            str(p if Path(p).is_absolute() else (base / p).resolve()) for p in paths
        )
        return cls(**kwargs)

    def sample(self, rng: np.random.Generator) -> ObjectSpec:
        """Draw one spec; every draw comes from ``rng`` in a fixed order."""
        shape = self.shapes[int(rng.integers(len(self.shapes)))]
        a, b, c = (self.size_m.sample(rng) for _ in range(3))
        ratio = self.length_ratio.sample(rng)
        mesh_path = None
        if shape in ("sphere",):
            size = (a, a, a)
        elif shape in ("cylinder", "capsule"):
            length = min(max(a * ratio, self.size_m.low), self.size_m.high)
            size = (a, max(length, a) if shape == "capsule" else length, a)
        else:
            size = (a, b, c)
        if shape == "mesh":
            mesh_path = self.mesh_paths[int(rng.integers(len(self.mesh_paths)))]
        return ObjectSpec(
            shape=shape,
            size_m=size,
            mass_kg=self.mass_kg.sample(rng),
            spring_stiffness_n_per_m=self.spring_stiffness_n_per_m.sample(rng),
            spring_damping_n_s_per_m=self.spring_damping_n_s_per_m.sample(rng),
            friction=self.friction.sample(rng),
            strain_limit=self.strain_limit.sample(rng),
            mesh_path=mesh_path,
            allow_implausible=self.allow_implausible,
        ).check_plausible()
