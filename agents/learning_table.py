"""The paper's learning table: (weight, D, …) → (grasp force, palm travel), refined by use.

Phase I (``build``): every training object's probe keys are linked to its oracle minimum
grasp force and palm travel. Phase II (``retrieve``): an unknown object's measured keys are
looked up — the paper's nearest neighbour, or inverse-distance interpolation between the
k nearest — with a safety margin on top. The recursion of the title (``update``): each
grasp at run time refines the table — a failure raises the force stored around the query,
a success lowers it towards the largest force known to fail there, and an object far from
every entry is inserted as a new one.

Keys are compared on a log scale, standardized by the training entries (weights and
stiffnesses span decades). By default the table stores force per unit weight, F*/W: it is
nearly constant across weights (F* ≈ W(1 + a/g)/(2μ) for a rigid body), so few labels
cover many weights (docs/measurements.md, 'Design notes': 3.7% median excess from 10
labels, against 38% at 30 for the raw force).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from softgrasp.envs.labels.oracle_labels import OracleLabel, feasible
from softgrasp.envs.rig.oracle import MIN_FRICTION
from softgrasp.envs.util.files import atomic_write_json, read_json
from softgrasp.envs.util.validation import Bounds, check_range

SCHEMA_VERSION = 1
MODES = ("nearest", "interpolate")
UNITS = {"force_n": "N", "palm_travel_m": "m", "weight_n": "N", "basis_n": "N (W / μ̂)",
         "ratio": "force / weight (times μ̂ with friction_ratio)",
         "keys": "the observation's own units (see key_names)"}
_TINY = 1e-12
_D_KEY = "deformability_n_per_m"
_ENTRY_RANGE = Bounds(0.0, math.inf, True, False)


def _check_entry(names: Sequence[str], obs: np.ndarray, force_n: float, what: str) -> None:
    """No negative or non-finite force, D or weight reaches a table: refuse it, named."""
    check_range(f"{what}: force_n", force_n, Bounds(0.0, math.inf, False, False))
    for name in (_D_KEY, "weight_n"):
        if name in names:
            check_range(f"{what}: {name}", float(obs[list(names).index(name)]),
                        Bounds(0.0, math.inf, False, False))


@dataclass(frozen=True)
class TableSettings:
    """How the table keys, retrieves and refines."""

    keys: tuple[str, ...] = ("weight_n", "deformability_n_per_m", "extent_x_m")
    """Observation entries the table is keyed by (names from ``observation_names``)."""
    mode: str = "interpolate"
    """"nearest" (the paper's lookup) or "interpolate" (inverse-distance, k neighbours)."""
    neighbours: int = 4
    """k of the inverse-distance interpolation and of the refined neighbourhood."""
    idw_power: float = 2.0
    """Inverse-distance weights are 1 / distance^power."""
    safety_margin: float = 0.05
    """Retrieved force and travel are multiplied by (1 + margin)."""
    store_ratio: bool = True
    """Store F*/W (True) or F* itself (False)."""
    friction_ratio: bool = True
    """With ``store_ratio`` and the probed friction among the observations, store F* μ̂ / W:
    the rigid Coulomb force is W (1 + a/g) / (2 μ), so the stored value then varies little
    with friction, as F*/W varies little with weight."""
    refine_up: float = 0.08
    """A failure raises the neighbourhood's stored value by up to this fraction."""
    refine_down: float = 0.01
    """A success lowers it by up to this fraction (never below a known failure). Chosen on
    train-family objects only by benchmarks/bench_refinement.py (docs/measurements.md,
    'Refinement steps')."""
    insert_distance: float = 0.5
    """A query farther than this (standardized log units) from every entry is inserted."""
    oracle_tol: float = 0.02
    """Relative width of the oracle's bracket: the stored F* may be this much above F*."""

    def __post_init__(self) -> None:
        if not self.keys or len(set(self.keys)) != len(self.keys):
            raise ValueError(f"TableSettings.keys={self.keys!r} must be distinct and non-empty")
        if self.mode not in MODES:
            raise ValueError(f"TableSettings.mode={self.mode!r} is unknown; allowed: {MODES}")
        check_range("TableSettings.neighbours", self.neighbours, Bounds(1, 1000, integer=True))
        check_range("TableSettings.idw_power", self.idw_power, Bounds(0.0, 10.0, False, True))
        check_range("TableSettings.safety_margin", self.safety_margin, Bounds(0.0, 1.0, True, True))
        check_range("TableSettings.refine_up", self.refine_up, Bounds(0.0, 1.0, True, True))
        check_range("TableSettings.refine_down", self.refine_down, Bounds(0.0, 1.0, True, False))
        check_range("TableSettings.insert_distance", self.insert_distance,
                    Bounds(0.0, math.inf, False, False))
        check_range("TableSettings.oracle_tol", self.oracle_tol, Bounds(0.0, 1.0, True, False))


@dataclass(frozen=True)
class Retrieval:
    """What the table answers for one query."""

    force_n: float
    palm_travel_m: float
    """The travel expected at ``force_n``: the force times the neighbours' travel per newton
    (scaled by their D over the query's where D is a key)."""
    outside_hull: bool
    """True when the query's keys lie outside the convex hull of the table's keys."""
    neighbours: tuple[int, ...]
    distances: tuple[float, ...]


class LearningTable:
    """Entries of (keys) → (stored value, palm travel), with the normalization of the keys."""

    def __init__(self, settings: TableSettings, observation_names: Sequence[str]) -> None:
        missing = [k for k in settings.keys if k not in observation_names]
        if missing:
            raise ValueError(f"table keys {missing} are not in the observation names"
                             f" {tuple(observation_names)}")
        self.settings = settings
        self.observation_names = tuple(observation_names)
        self._key_idx = [self.observation_names.index(k) for k in settings.keys]
        self._weight_idx = self.observation_names.index("weight_n")
        self._mu_idx = (self.observation_names.index("friction") if settings.store_ratio
                        and settings.friction_ratio and "friction" in self.observation_names
                        else None)
        self.keys = np.zeros((0, len(settings.keys)))
        self.value = np.zeros(0)
        self.lower = np.zeros(0)
        self.travel_m = np.zeros(0)
        self.weight_n = np.zeros(0)
        self.basis_n = np.zeros(0)
        self.source: list[str] = []
        self._mean = np.zeros(len(settings.keys))
        self._std = np.ones(len(settings.keys))
        self._hull = None

    def __len__(self) -> int:
        return len(self.value)

    # -- phase I ----------------------------------------------------------------------------
    @classmethod
    def build(cls, labels: Sequence[OracleLabel], observation_names: Sequence[str],
              settings: TableSettings | None = None) -> LearningTable:
        """Link each feasible label's keys to its oracle force and travel."""
        table = cls(settings or TableSettings(), observation_names)
        good = feasible(labels)
        if not good:
            raise ValueError("no feasible oracle label to build a learning table from")
        obs = np.stack([lab.observation for lab in good]).astype(float)
        for lab, o in zip(good, obs, strict=True):
            _check_entry(table.observation_names, o, lab.force_n, f"label of {lab.spec}")
        logs = table._log_keys(obs)
        table._mean = logs.mean(axis=0)
        std = logs.std(axis=0)
        table._std = np.where(std > _TINY, std, 1.0)
        for lab, o in zip(good, obs, strict=True):
            table._insert(o, lab.force_n, lab.palm_travel_m, "oracle",
                          lower_force_n=lab.force_n / (1.0 + table.settings.oracle_tol))
        return table

    def _log_keys(self, obs: np.ndarray) -> np.ndarray:
        keys = np.atleast_2d(obs)[:, self._key_idx]
        return np.log(np.maximum(keys, _TINY))

    def _normalize(self, obs: np.ndarray) -> np.ndarray:
        return (self._log_keys(obs) - self._mean) / self._std

    def normalized_keys(self, observation: np.ndarray) -> np.ndarray:
        """The query's keys as the table compares them: log, standardized by the training
        entries (a calibration's neighbourhoods are measured here)."""
        return self._normalize(self._check_obs(observation))[0]

    def _basis(self, obs: np.ndarray) -> float:
        """What a stored ratio is of: W, or W / μ̂ with ``friction_ratio`` (N)."""
        w = float(obs[self._weight_idx])
        if self._mu_idx is None:
            return w
        return w / max(float(obs[self._mu_idx]), MIN_FRICTION)

    def _to_value(self, force_n: float, weight_n: float) -> float:
        return force_n / max(weight_n, _TINY) if self.settings.store_ratio else force_n

    def _to_force(self, value: np.ndarray | float, weight_n: float) -> np.ndarray | float:
        return value * weight_n if self.settings.store_ratio else value

    def _insert(self, obs: np.ndarray, force_n: float, travel_m: float, source: str,
                lower_force_n: float = 0.0) -> None:
        w = float(obs[self._weight_idx])
        basis = self._basis(obs)
        self.keys = np.vstack([self.keys, self._normalize(obs)])
        self.value = np.append(self.value, self._to_value(force_n, basis))
        self.lower = np.append(self.lower, self._to_value(lower_force_n, basis))
        self.basis_n = np.append(self.basis_n, basis)
        self.travel_m = np.append(self.travel_m, travel_m)
        self.weight_n = np.append(self.weight_n, w)
        self.source.append(source)
        self._hull = None

    # -- phase II ---------------------------------------------------------------------------
    def _check_obs(self, observation: np.ndarray) -> np.ndarray:
        obs = np.asarray(observation, dtype=float).reshape(-1)
        if obs.shape[0] != len(self.observation_names):
            raise ValueError(
                f"observation has {obs.shape[0]} entries but the table was built for"
                f" {len(self.observation_names)}: {self.observation_names}"
            )
        if not np.all(np.isfinite(obs)):
            raise ValueError(f"observation {obs} is not finite")
        return obs

    def _neighbourhood(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Indices, distances and normalized weights (max 1) of the k nearest entries."""
        d = np.linalg.norm(self.keys - q, axis=1)
        k = 1 if self.settings.mode == "nearest" else min(self.settings.neighbours, len(d))
        idx = np.argsort(d, kind="stable")[:k]
        if d[idx[0]] < _TINY:
            w = (d[idx] < _TINY).astype(float)
        else:
            w = 1.0 / d[idx] ** self.settings.idw_power
        return idx, d[idx], w / w.max()

    def retrieve(self, observation: np.ndarray) -> Retrieval:
        """The paper's phase II(c): map the measured keys into the table."""
        if len(self) == 0:
            raise ValueError("the learning table is empty: build it from oracle labels first")
        obs = self._check_obs(observation)
        q = self._normalize(obs)[0]
        idx, dist, w = self._neighbourhood(q)
        value = float(np.dot(w, self.value[idx]) / w.sum())
        scale = 1.0 + self.settings.safety_margin
        force = float(self._to_force(value, self._basis(obs))) * scale
        travel = force * self._compliance(idx, w, q)
        return Retrieval(force, travel, self._outside_hull(q), tuple(int(i) for i in idx),
                         tuple(float(x) for x in dist))

    def _compliance(self, idx: np.ndarray, w: np.ndarray, q: np.ndarray) -> float:
        """Palm travel per newton at the query, m/N: the neighbours' travel over force,
        each times its own D and over the query's when D is a key (x ≈ F / 2D: objects of
        other stiffness then still inform it)."""
        force = np.maximum(np.asarray(self._to_force(self.value[idx], self.basis_n[idx])),
                           _TINY)
        comp = self.travel_m[idx] / force
        if _D_KEY not in self.settings.keys:
            return float(np.dot(w, comp) / w.sum())
        j = self.settings.keys.index(_D_KEY)
        log_d = self.keys[idx, j] * self._std[j] + self._mean[j]
        log_q = q[j] * self._std[j] + self._mean[j]
        return float(np.dot(w, comp * np.exp(log_d)) / w.sum() / np.exp(log_q))

    def _outside_hull(self, q: np.ndarray) -> bool:
        n, dim = self.keys.shape
        if self._hull is None and n > dim + 1:
            from scipy.spatial import Delaunay, QhullError

            try:
                self._hull = Delaunay(self.keys)
            except QhullError:  # degenerate (e.g. a key constant over the table)
                self._hull = False
        if self._hull:
            return bool(self._hull.find_simplex(q[None, :])[0] < 0)
        lo, hi = self.keys.min(axis=0), self.keys.max(axis=0)
        return bool(np.any(q < lo - _TINY) or np.any(q > hi + _TINY))

    # -- recursion ----------------------------------------------------------------------------
    def update(self, observation: np.ndarray, command_n: float, outcome: str,
               palm_travel_m: float = 0.0) -> str:
        """Refine the table with one run-time grasp; returns what it did.

        "ignored": the trial diverged (a simulator failure says nothing about the force).
        "inserted": the query was farther than ``insert_distance`` from every entry.
        "raised": a failure — each neighbour's value rises to at least the failed command's
        and by up to ``refine_up`` more (weighted by closeness); the failed value becomes
        its known lower bound. "lowered": a success — each neighbour's value falls by up to
        ``refine_down``, never below its known lower bound times (1 + ``refine_down``).
        """
        obs = self._check_obs(observation)
        if not (math.isfinite(command_n) and command_n >= 0):
            raise ValueError(f"command_n={command_n!r} must be finite and >= 0")
        if outcome == "diverged":  # the simulator failed, not the grasp: nothing learned
            return "ignored"
        success = outcome == "success"
        s = self.settings
        q = self._normalize(obs)[0]
        w_query = self._basis(obs)
        # An empty table has no neighbourhood: the first grasp is simply inserted.
        far = len(self) == 0
        if not far:
            idx, dist, w = self._neighbourhood(q)
            far = dist[0] > s.insert_distance
        if far:
            if success:
                # The command came from retrieve and carries the margin already: store the
                # estimate it was made from, so the margin is applied once, at retrieval.
                scale = 1.0 + s.safety_margin
                self._insert(obs, command_n / scale, palm_travel_m / scale, "refined")
            else:
                self._insert(obs, command_n * (1 + s.refine_up), palm_travel_m, "refined",
                             lower_force_n=command_n)
            return "inserted"
        if success:
            floor = self.lower[idx] * (1 + s.refine_down)
            lowered = self.value[idx] * (1 - s.refine_down * w)
            self.value[idx] = np.maximum(np.minimum(lowered, self.value[idx]), floor)
            return "lowered"
        cmd_value = self._to_value(command_n, w_query)
        self.lower[idx] = np.maximum(self.lower[idx], cmd_value * w)
        raised = np.maximum(self.value[idx], cmd_value) * (1 + s.refine_up * w)
        self.value[idx] = np.where(w > 0, raised, self.value[idx])
        return "raised"

    # -- persistence ----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "schema_version": SCHEMA_VERSION,
            "units": UNITS,
            "settings": {**asdict(self.settings), "keys": list(self.settings.keys)},
            "observation_names": list(self.observation_names),
            "key_names": list(self.settings.keys),
            "normalization": {"log_mean": self._mean.tolist(), "log_std": self._std.tolist()},
            "entries": [
                {"keys": k.tolist(), "value": float(v), "lower": float(lo),
                 "palm_travel_m": float(t), "weight_n": float(wt), "source": src,
                 "force_n": float(self._to_force(v, bs)),
                 **({"basis_n": float(bs)} if self._mu_idx is not None else {})}
                for k, v, lo, t, wt, bs, src in zip(self.keys, self.value, self.lower,
                                                    self.travel_m, self.weight_n,
                                                    self.basis_n, self.source, strict=True)
            ],
        }

    def save(self, path: str | Path) -> Path:
        """Write JSON atomically (a temporary file, then a rename)."""
        path = Path(path)
        atomic_write_json(path, self.to_dict())
        return path

    @classmethod
    def load(cls, path: str | Path) -> LearningTable:
        path = Path(path)
        data = read_json(path, "learning table")
        if not isinstance(data, dict) or data.get("schema_version") != SCHEMA_VERSION:
            found = data.get("schema_version") if isinstance(data, dict) else None
            raise ValueError(f"learning table {path} has schema_version={found!r}; this version"
                             f" reads schema_version={SCHEMA_VERSION}")
        try:
            raw = data["settings"]
            known = {f.name for f in fields(TableSettings)}
            settings = TableSettings(**{k: tuple(v) if k == "keys" else v
                                        for k, v in raw.items() if k in known})
            if list(settings.keys) != data["key_names"]:
                raise ValueError(f"key_names {data['key_names']} do not match the settings'"
                                 f" keys {list(settings.keys)}")
            table = cls(settings, data["observation_names"])
            norm = data["normalization"]
            table._mean = np.asarray(norm["log_mean"], dtype=float)
            table._std = np.asarray(norm["log_std"], dtype=float)
            entries = data["entries"]
            dim = len(settings.keys)
            if any(len(e["keys"]) != dim for e in entries) or len(table._mean) != dim:
                raise ValueError(f"entries' keys do not have the {dim} key_names {settings.keys}")
            table.keys = np.asarray([e["keys"] for e in entries], dtype=float).reshape(-1, dim)
            table.value = np.asarray([e["value"] for e in entries], dtype=float)
            table.lower = np.asarray([e["lower"] for e in entries], dtype=float)
            table.travel_m = np.asarray([e["palm_travel_m"] for e in entries], dtype=float)
            table.weight_n = np.asarray([e["weight_n"] for e in entries], dtype=float)
            table.basis_n = np.asarray([e.get("basis_n", e["weight_n"]) for e in entries],
                                       dtype=float)
            table.source = [str(e["source"]) for e in entries]
            for i, e in enumerate(entries):
                for name in ("value", "lower", "force_n", "palm_travel_m", "weight_n"):
                    check_range(f"entries[{i}].{name}", e.get(name, 0.0), _ENTRY_RANGE)
            if not np.all(np.isfinite(table.keys)):
                raise ValueError("entries' keys are not all finite")
        except (KeyError, TypeError) as exc:
            raise ValueError(f"learning table {path} is missing or mistypes {exc}") from exc
        except ValueError as exc:
            raise ValueError(f"learning table {path}: {exc}") from exc
        return table
