"""One way to check a setting: a range type, a range check, a choice check.

Every dataclass of settings validates its fields here, so a bad value fails at
construction with one message shape: the field's name, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Collection, Mapping
from typing import Any, NamedTuple, TypeVar

import numpy as np


class Bounds(NamedTuple):
    """An interval of allowed numbers; ``integer`` also refuses non-integral values."""

    low: float
    high: float
    low_inclusive: bool = True
    high_inclusive: bool = True
    integer: bool = False

    def text(self) -> str:
        """The interval as mathematicians write it, e.g. ``(0, inf)`` or ``[1, 1000]``."""
        lo = "[" if self.low_inclusive else "("
        hi = "]" if self.high_inclusive else ")"
        return f"{lo}{self.low:g}, {self.high:g}{hi}"


POSITIVE = Bounds(0.0, math.inf, False, False)
NON_NEGATIVE = Bounds(0.0, math.inf, True, False)
FRACTION = Bounds(0.0, 1.0, False, False)
"""Open (0, 1)."""


def is_number(value: Any) -> bool:
    """A finite int or float (numpy scalars included), never a bool."""
    return (
        isinstance(value, (int, float, np.integer, np.floating))
        and not isinstance(value, (bool, np.bool_))
        and math.isfinite(float(value))
    )


def check_range(name: str, value: Any, bounds: Bounds | tuple) -> None:
    """Raise ``ValueError`` naming ``name``, ``value`` and the allowed range if out of it."""
    b = Bounds(*bounds)
    ok = (
        is_number(value)
        and (value >= b.low if b.low_inclusive else value > b.low)
        and (value <= b.high if b.high_inclusive else value < b.high)
    )
    if ok and b.integer:
        ok = isinstance(value, (int, np.integer))
    if not ok:
        kind = "an integer" if b.integer else "a number"
        raise ValueError(f"{name}={value!r} is outside the allowed range {b.text()}"
                         + (f" (must be {kind})" if not is_number(value) or b.integer else ""))


def check_sequence(name: str, value: Any, bounds: Bounds | tuple, what: str) -> tuple:
    """A non-empty list or tuple of numbers each within ``bounds``, returned as a tuple;
    ``what`` names the entries in the message (e.g. "layer widths")."""
    if not isinstance(value, (tuple, list)) or not value:
        raise ValueError(f"{name}={value!r} must be a non-empty tuple of {what}")
    for v in value:
        check_range(name, v, bounds)
    return tuple(value)


def check_choice(name: str, value: Any, allowed: Collection[Any]) -> None:
    """Raise ``ValueError`` unless ``value`` is one of ``allowed``."""
    if value not in allowed:
        raise ValueError(f"{name}={value!r} is unknown; allowed: {tuple(allowed)}")


def check_bool(name: str, value: Any) -> None:
    if not isinstance(value, bool):
        raise ValueError(f"{name}={value!r} must be a bool (true or false)")


def validate_fields(obj: object, bounds: Mapping[str, Bounds | tuple]) -> None:
    """:func:`check_range` of each named field of ``obj``, named ``Class.field``."""
    for name, rng in bounds.items():
        check_range(f"{type(obj).__name__}.{name}", getattr(obj, name), rng)


_Settings = TypeVar("_Settings")


def settings_to_dict(settings: Any) -> dict[str, Any]:
    """A settings dataclass as JSON-ready fields (tuples become lists)."""
    d = dataclasses.asdict(settings)
    return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


def settings_from_dict(cls: type[_Settings], d: Mapping[str, Any]) -> _Settings:
    """The inverse of :func:`settings_to_dict`; an unknown field is a ``ValueError`` that
    names it and the allowed ones (the class validates the values)."""
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(d) - names)
    if unknown:
        raise ValueError(f"unknown {cls.__name__} field(s) {unknown}; allowed: {sorted(names)}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})
