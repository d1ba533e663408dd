"""Object families: ranges of :class:`~softgrasp.envs.model.objects.ObjectSpec` fields drawn
from one seeded generator, read from YAML in ``configs/objects/``.

A family gives its stiffness the way a spec does, by exactly one of
``objects.STIFFNESS_FIELDS`` (a range of it), and its damping by ``spring_damping_n_s_per_m``
or one of ``objects.MATERIAL_DAMPING_FIELDS``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from softgrasp.envs.model.generic.regions import Region, parse_regions
from softgrasp.envs.model.generic.spring_laws import FIELDS as LAW_FIELDS
from softgrasp.envs.model.objects import (
    _FRICTION_RANGE,
    MATERIAL_DAMPING_FIELDS,
    OBJECTS_DIR,
    SHAPES,
    STIFFNESS_FIELDS,
    ObjectSpec,
)
from softgrasp.envs.util.validation import check_range

_SCALES = ("uniform", "log")
# Fields a family draws, in this order (the order is part of the seeded stream): the one
# stiffness field takes the stiffness slot, a material damping field the damping slot, and
# poisson_ratio, when given, is drawn last, so a paper-mode family's stream is unchanged.
_DRAWN_FIELDS = (
    "size_m",
    "length_ratio",
    "mass_kg",
    *STIFFNESS_FIELDS,
    "spring_damping_n_s_per_m",
    *MATERIAL_DAMPING_FIELDS,
    "friction",
    "strain_limit",
    "poisson_ratio",
    *LAW_FIELDS,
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
    spring_stiffness_n_per_m: Range | None = None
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
    youngs_modulus_pa: Range | None = None
    target_deformability_n_per_m: Range | None = None
    retardation_time_s: Range | None = None
    target_damping_n_s_per_m: Range | None = None
    poisson_ratio: Range | None = None
    regions: tuple[Region, ...] | None = None
    """Parts of their own material in every object drawn, as given (``ObjectSpec.regions``);
    they draw nothing, so a family's stream is the same with and without them."""
    stiffening_strain: Range | None = None
    stiffening_ratio: Range | None = None
    yield_strain: Range | None = None
    """Spring laws (``ObjectSpec``'s fields of the same names), drawn last and only where
    given, so that a family without them draws what it always drew."""

    def __post_init__(self) -> None:
        given = [f for f in STIFFNESS_FIELDS if getattr(self, f) is not None]
        if len(given) != 1:
            raise ValueError(f"family {self.name!r}: give exactly one of"
                             f" {', '.join(STIFFNESS_FIELDS)} (got {given or 'none'})")
        damping = [f for f in MATERIAL_DAMPING_FIELDS if getattr(self, f) is not None]
        if len(damping) > 1:
            raise ValueError(f"family {self.name!r}: give at most one of {damping}")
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
        if (self.stiffening_strain is None) != (self.stiffening_ratio is None):
            raise ValueError(f"family {self.name!r}: stiffening_strain and stiffening_ratio"
                             " come together (a knee and the slope past it)")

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
        for required in ("name", "shapes", "size_m", "mass_kg"):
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
        if "regions" in data:
            kwargs["regions"] = parse_regions(data["regions"])
        paths = data.get("mesh_paths", ())
        base = base_dir or OBJECTS_DIR
        kwargs["mesh_paths"] = tuple(
            str(p if Path(p).is_absolute() else (base / p).resolve()) for p in paths
        )
        return cls(**kwargs)

    @property
    def stiffness_field(self) -> str:
        """The one of ``objects.STIFFNESS_FIELDS`` this family draws."""
        return next(f for f in STIFFNESS_FIELDS if getattr(self, f) is not None)

    @property
    def damping_field(self) -> str:
        """The damping field drawn: a material one when given, else the paper's."""
        return next((f for f in MATERIAL_DAMPING_FIELDS if getattr(self, f) is not None),
                    "spring_damping_n_s_per_m")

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
        drawn: dict[str, Any] = {"mass_kg": self.mass_kg.sample(rng)}
        for name in (self.stiffness_field, self.damping_field, "friction", "strain_limit"):
            drawn[name] = getattr(self, name).sample(rng)
        if self.poisson_ratio is not None:
            drawn["poisson_ratio"] = self.poisson_ratio.sample(rng)
        for name in LAW_FIELDS:
            if getattr(self, name) is not None:
                drawn[name] = getattr(self, name).sample(rng)
        return ObjectSpec(shape=shape, size_m=size, mesh_path=mesh_path, regions=self.regions,
                          allow_implausible=self.allow_implausible, **drawn).check_plausible()
