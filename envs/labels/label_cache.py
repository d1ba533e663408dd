"""The oracle label cache's entries: a schema version and a checksum around each label.

An entry is ``{"schema_version", "sha256", "label"}``; ``sha256`` is the digest of the
label's strict JSON (sorted keys, no spaces), so an entry that was truncated, overwritten or
edited by hand no longer matches. An entry that fails to read, to parse, to match its
checksum or to validate (the ranges a fresh label has) is named in a warning, moved aside
beside the cache (``<name>.bad``, or ``.bad.1`` …) and relabelled by its caller: a damaged
cache costs a recomputation, never a traceback or a poisoned table.
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from softgrasp.envs.util.files import atomic_write_json, strict_json

CACHE_SCHEMA = 1
"""Bumped whenever an entry's layout changes (part of the cache key)."""
_D_NAME = "deformability_n_per_m"
_WEIGHT_NAME = "weight_n"


class CacheWarning(UserWarning):
    """A cache entry was unusable, moved aside and recomputed."""


def checksum(label_dict: dict[str, Any]) -> str:
    """sha256 of a label's strict JSON, the form in which it is stored."""
    text = json.dumps(strict_json(label_dict), sort_keys=True, separators=(",", ":"),
                      allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def write_entry(path: Path, label_dict: dict[str, Any]) -> None:
    """Store one label with its schema version and checksum (atomically)."""
    atomic_write_json(path, {"schema_version": CACHE_SCHEMA, "sha256": checksum(label_dict),
                             "label": label_dict}, indent=None)


def check_label(label: Any, observation_names: Sequence[str]) -> None:
    """Raise ``ValueError`` naming the field, its value and the allowed range where a label
    holds what no fresh label can (a negative or non-finite force, D or weight)."""
    obs = [float(v) for v in label.observation]
    if len(obs) != len(observation_names):
        raise ValueError(f"observation has {len(obs)} entries; allowed: exactly"
                         f" {len(observation_names)} ({tuple(observation_names)})")
    if not all(math.isfinite(v) for v in obs):
        raise ValueError(f"observation={obs} is not finite; allowed: finite numbers")
    if label.probe_ok:
        for name in (_D_NAME, _WEIGHT_NAME):
            v = obs[list(observation_names).index(name)] if name in observation_names else 1.0
            if not v > 0:
                raise ValueError(f"observation {name}={v!r} is outside the allowed range (0, inf)")
    if label.feasible and not (math.isfinite(label.force_n) and label.force_n > 0):
        raise ValueError(f"force_n={label.force_n!r} of a feasible label is outside the allowed"
                         " range (0, inf)")
    if not label.feasible and not (label.force_n == math.inf or label.force_n >= 0):
        raise ValueError(f"force_n={label.force_n!r} is outside the allowed range [0, inf]")
    for name in ("palm_travel_m", "lower_force_n"):
        v = getattr(label, name)
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{name}={v!r} is outside the allowed range [0, inf)")
    if not label.crush_force_n > 0:
        raise ValueError(f"crush_force_n={label.crush_force_n!r} is outside the allowed range"
                         " (0, inf]")
    if not (isinstance(label.trials, int) and label.trials >= 0):
        raise ValueError(f"trials={label.trials!r} is outside the allowed range [0, inf)"
                         " (must be an integer)")


def read_entry(path: Path, from_dict: Callable[[dict[str, Any]], Any], spec_dict: dict[str, Any],
               observation_names: Sequence[str]) -> Any | None:
    """The label stored at ``path``, or None: when there is none, or when it is unusable
    (then it is moved aside with a :class:`CacheWarning` that names it and says why)."""
    if not path.is_file():
        return None
    try:
        why = _why_unusable(path, from_dict, spec_dict, observation_names)
    except Exception as exc:  # noqa: BLE001 - any damage is the entry's, not the run's
        why = f"{type(exc).__name__}: {exc}"
    if isinstance(why, str):
        aside = _move_aside(path)
        warnings.warn(f"oracle label cache entry {path} is unusable ({why}); moved aside to"
                      f" {aside} and relabelled", CacheWarning, stacklevel=2)
        return None
    return why


def _why_unusable(path: Path, from_dict: Callable[[dict[str, Any]], Any],
                  spec_dict: dict[str, Any], observation_names: Sequence[str]) -> Any:
    """The label, or a string saying why the entry cannot be used."""
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        return "not UTF-8 text"
    except json.JSONDecodeError as exc:
        return f"not valid JSON: {exc}"
    if not isinstance(data, dict) or data.get("schema_version") != CACHE_SCHEMA:
        found = data.get("schema_version") if isinstance(data, dict) else type(data).__name__
        return f"schema_version={found!r}; allowed: {CACHE_SCHEMA}"
    raw = data.get("label")
    if not isinstance(raw, dict) or data.get("sha256") != checksum(raw):
        return "its checksum does not match its content"
    if _fields(raw.get("spec")) != _fields(spec_dict):  # the file's name holds the mesh's hash
        return "it holds another object's label"
    try:
        label = from_dict(raw)
        check_label(label, observation_names)
    except (KeyError, TypeError, ValueError) as exc:
        return f"{type(exc).__name__}: {exc}"
    return label


def _fields(spec: Any) -> Any:
    if not isinstance(spec, dict):
        return spec
    return strict_json({k: v for k, v in spec.items() if k != "mesh_path"})


def _move_aside(path: Path) -> Path:
    for n in range(1000):
        aside = path.with_name(path.name + (".bad" if n == 0 else f".bad.{n}"))
        if not aside.exists():
            path.replace(aside)
            return aside
    path.unlink()
    return path
