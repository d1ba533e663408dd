"""The paper's procedures on the two-palm rig, written against ``GraspBackend`` only.

- :func:`measure_deformability` — section III: press with known forces, measure the palm
  displacement, fit f = D·x (the data of Fig. 5).
- :func:`measure_damping` — section III: reach known displacements at known rates; the
  force while moving minus the force once held (the spring part) is the damped part; fit mu.
- :func:`grasp_trial` — squeeze, lift by h, hold for t, and say what happened.
- :func:`min_grasp_force` — phase I(c), "determine force necessary to grasp known object by
  iteratively lifting object": the oracle that labels training data and scores methods.

Displacements are measured on the palm gap: ``x = gap_reference - gap``, the object's
compression between the palms, so D is the object's stiffness between two plates (N/m).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from envs.lattice import Lattice
from envs.objects import ObjectSpec, check_range
from envs.physics.base import GRAVITY_M_S2, GraspBackend, Sensors, SimulationDiverged
from envs.physics.base import lift_peak_accel_m_s2 as _peak_accel

OUTCOMES = ("success", "slipped", "dropped", "crushed")
CONTROL_MODES = ("force", "displacement")
_POS = (0.0, math.inf, False, False)
_NONNEG = (0.0, math.inf, True, False)
_FRACTION = (0.0, 1.0, False, False)


def _validate(obj: object, bounds: dict[str, tuple[float, float, bool, bool]]) -> None:
    for name, rng in bounds.items():
        check_range(f"{type(obj).__name__}.{name}", getattr(obj, name), rng)


@dataclass(frozen=True)
class TrialSettings:
    """Timing and tolerances of one grasp trial (squeeze → lift → hold)."""

    squeeze_ramp_s: float = 0.1
    """Time over which the squeeze force is ramped in (avoids an impact on contact)."""
    squeeze_settle_s: float = 0.15
    """Time the squeeze is held before lifting; the steady force is averaged over its end."""
    approach_rate_m_s: float = 0.2
    """Displacement mode: closing speed of the palm gap."""
    lift_height_m: float = 0.05
    """Lift height h."""
    lift_duration_s: float = 0.4
    """Duration of the minimum-jerk lift; sets the peak acceleration a_max."""
    hold_s: float = 0.2
    """Time the object is held at height before the outcome is judged."""
    slip_tolerance_m: float = 0.005
    """The object may trail the palms by this much and still count as lifted."""
    drop_fraction: float = 0.5
    """Risen less than this fraction of h at the end: dropped (else, if trailing: slipped)."""
    samples: int = 5
    """Sensor readings per phase (strain and trail are checked at each)."""

    def __post_init__(self) -> None:
        _validate(self, {
            "squeeze_ramp_s": _NONNEG, "squeeze_settle_s": _POS, "approach_rate_m_s": _POS,
            "lift_height_m": _POS, "lift_duration_s": _POS, "hold_s": _NONNEG,
            "slip_tolerance_m": _POS, "drop_fraction": _FRACTION, "samples": (1, 1000, True, True),
        })

    def lift_peak_accel_m_s2(self) -> float:
        return _peak_accel(self.lift_height_m, self.lift_duration_s)


@dataclass(frozen=True)
class GraspOutcome:
    """What one grasp trial did. Forces in N, lengths in m, times in s."""

    outcome: str
    """One of ``OUTCOMES``."""
    command: float
    """The force (N) or palm travel (m) commanded."""
    control_mode: str
    steady_force_n: float
    """Mean palm force over the end of the squeeze, before lifting."""
    palm_travel_m: float
    """Each palm's travel from first touch: (rest width - palm gap) / 2."""
    lift_height_m: float
    """How far the object's lowest point rose."""
    max_strain: float
    """Largest squeeze strain of the object: 1 - its x-extent / its rest x-extent."""
    wall_time_s: float
    sim_time_s: float

    @property
    def success(self) -> bool:
        return self.outcome == "success"

    @property
    def slipped(self) -> bool:
        return self.outcome == "slipped"

    @property
    def dropped(self) -> bool:
        return self.outcome == "dropped"

    @property
    def crushed(self) -> bool:
        return self.outcome == "crushed"


def _sample(backend: GraspBackend, duration_s: float, samples: int) -> list[Sensors]:
    return [backend.advance(duration_s / samples) for _ in range(samples)]


def _x_extent(s: Sensors) -> np.ndarray:
    return s.bbox_max_m[:, 0] - s.bbox_min_m[:, 0]


def _close_gap(backend: GraspBackend, rest: Sensors, gap_m: np.ndarray, rate_m_s: float) -> float:
    """Command the palms from ``rest``'s gap to ``gap_m`` at ``rate_m_s``; return the time
    the slowest copy needs to get there, s."""
    backend.squeeze_gap(gap_m, rate_m_s)
    return max(float(np.max(rest.palm_gap_m - gap_m)), 0.0) / rate_m_s


def _close_to_touch(backend: GraspBackend, rest: Sensors, rate_m_s: float) -> None:
    """Close the open palms to the object's rest width (its bounding box, as a camera sees
    it) at ``rate_m_s``: the squeeze then starts at contact, whatever the force controller's
    own approach speed."""
    backend.advance(_close_gap(backend, rest, _x_extent(rest), rate_m_s))


def grasp_trial(
    backend: GraspBackend,
    spec: ObjectSpec,
    command: float | np.ndarray,
    control_mode: str = "force",
    settings: TrialSettings | None = None,
    lattice: Lattice | None = None,
) -> list[GraspOutcome]:
    """Squeeze with ``command`` (N, or m of palm travel), lift by h, hold; judge the outcome.

    Returns one outcome per batch copy (``command`` may give one value per copy). The
    outcome is, in this order of precedence: crushed (strain above ``spec.strain_limit`` at
    any reading), dropped (risen less than ``drop_fraction``·h), slipped (trailing the palms
    by more than ``slip_tolerance_m``), else success.
    """
    if control_mode not in CONTROL_MODES:
        raise ValueError(f"control_mode={control_mode!r} is unknown; allowed: {CONTROL_MODES}")
    cfg = settings or TrialSettings()
    b = backend.batch_size
    cmd = np.broadcast_to(np.asarray(command, dtype=float), (b,)).copy()
    if not np.all(np.isfinite(cmd)) or np.any(cmd < 0):
        raise ValueError(f"command={command!r} must be finite and >= 0")
    wall0 = time.perf_counter()
    rest = backend.reset(spec, lattice)
    width0 = _x_extent(rest)
    if control_mode == "force":
        _close_to_touch(backend, rest, cfg.approach_rate_m_s)
        backend.squeeze_force(cmd, cfg.squeeze_ramp_s)
        approach_s = cfg.squeeze_ramp_s
    else:
        approach_s = _close_gap(backend, rest, width0 - 2.0 * cmd, cfg.approach_rate_m_s)
    readings = _sample(backend, approach_s, cfg.samples) if approach_s > 0 else []
    settle = _sample(backend, cfg.squeeze_settle_s, cfg.samples)
    tail = settle[len(settle) // 2 :]
    steady = np.mean([s.squeeze_force_n for s in tail], axis=0)
    gap = np.mean([s.palm_gap_m for s in tail], axis=0)
    before = settle[-1]
    backend.lift_to(before.lift_z_m + cfg.lift_height_m, cfg.lift_duration_s)
    readings += settle + _sample(backend, cfg.lift_duration_s, cfg.samples)
    if cfg.hold_s > 0:
        readings += _sample(backend, cfg.hold_s, cfg.samples)
    end = readings[-1]
    strain = np.max([1.0 - _x_extent(s) / width0 for s in readings], axis=0)
    risen = end.lowest_z_m - before.lowest_z_m
    trail = (end.lift_z_m - before.lift_z_m) - risen
    wall = time.perf_counter() - wall0
    outcomes = []
    for i in range(b):
        if strain[i] > spec.strain_limit:
            kind = "crushed"
        elif risen[i] < cfg.drop_fraction * cfg.lift_height_m:
            kind = "dropped"
        elif trail[i] > cfg.slip_tolerance_m:
            kind = "slipped"
        else:
            kind = "success"
        outcomes.append(
            GraspOutcome(
                outcome=kind,
                command=float(cmd[i]),
                control_mode=control_mode,
                steady_force_n=float(steady[i]),
                palm_travel_m=float((width0[i] - gap[i]) / 2.0),
                lift_height_m=float(risen[i]),
                max_strain=float(strain[i]),
                wall_time_s=wall / b,
                sim_time_s=float(end.time_s - rest.time_s),
            )
        )
    return outcomes


# -- deformability and damping -------------------------------------------------------------
@dataclass(frozen=True)
class ProbeSettings:
    """The light touch and the known forces of the deformability probe."""

    touch_force_n: float = 0.05
    """Light-touch force that fixes the reference gap (x = 0)."""
    forces_n: tuple[float, ...] = (0.5, 1.0, 1.5, 2.0)
    """Known squeeze forces, above the touch force."""
    ramp_s: float = 0.05
    settle_s: float = 0.15
    """Hold at each force before the gap is read (averaged over the second half)."""
    samples: int = 4
    approach_rate_m_s: float = 0.2
    """Closing speed of the palm gap on the way to first touch."""
    weigh_s: float = 0.05
    """Time over which the scale's reading is averaged into the weight."""
    damping_displacements_m: tuple[float, ...] = (0.001, 0.002, 0.003)
    """Known compressions held in the damping probe."""
    damping_rates_m_s: tuple[float, ...] = (0.01, 0.02, 0.03)
    """Closing speeds at which each displacement is reached."""

    def __post_init__(self) -> None:
        _validate(self, {"touch_force_n": _POS, "ramp_s": _NONNEG, "settle_s": _POS,
                         "samples": (1, 1000, True, True), "approach_rate_m_s": _POS,
                         "weigh_s": _NONNEG})
        if not self.forces_n or any(not f > self.touch_force_n for f in self.forces_n):
            raise ValueError(
                f"ProbeSettings.forces_n={self.forces_n!r} must be non-empty and each above"
                f" touch_force_n={self.touch_force_n}"
            )
        if len(self.damping_displacements_m) != len(self.damping_rates_m_s):
            raise ValueError(
                "ProbeSettings.damping_displacements_m and damping_rates_m_s must pair up"
                f" (got {len(self.damping_displacements_m)} and {len(self.damping_rates_m_s)})"
            )
        for name in ("damping_displacements_m", "damping_rates_m_s"):
            for v in getattr(self, name):
                check_range(f"ProbeSettings.{name}", v, _POS)


@dataclass(frozen=True)
class DeformabilityResult:
    """The fit f = D·x (+ f_0, see :func:`fit_line`), with its points (Fig. 5)."""

    deformability_n_per_m: float
    r_squared: float
    forces_n: np.ndarray
    """Known squeeze forces above the touch force (f - f_touch), N."""
    displacements_m: np.ndarray
    """Compression x = gap at touch - gap at that force, m."""
    sensed_forces_n: np.ndarray
    """Palm force the sensors read at each point (mean of both palms), N."""
    touch_gap_m: float
    sensed_touch_force_n: float
    weight_n: float
    """Scale reading while the object rested on the ground untouched."""
    extent_m: np.ndarray
    """The object's bounding-box extents (x, y, z) at rest, as a camera would give them."""


def fit_line(x: np.ndarray, f: np.ndarray) -> tuple[float, float, float]:
    """Least-squares line f = D·x + f_0: slope D, intercept f_0 and R².

    The paper fits f = D·x; the intercept absorbs the error of the light-touch reference
    (where exactly x = 0 lies), which would otherwise tilt D for curved surfaces whose
    contact area grows with the squeeze. With fewer than two distinct x, D is infinite.
    """
    x, f = np.asarray(x, dtype=float), np.asarray(f, dtype=float)
    xc = x - x.mean()
    denom = float(np.dot(xc, xc))
    if denom <= 0.0:
        return math.inf, float(f.mean()), 0.0
    slope = float(np.dot(xc, f - f.mean())) / denom
    intercept = float(f.mean() - slope * x.mean())
    return slope, intercept, _r_squared(f, slope * x + intercept)


def fit_through_origin(x: np.ndarray, f: np.ndarray) -> tuple[float, float]:
    """Least-squares slope of f = mu·v through the origin and its R² (about the mean)."""
    x, f = np.asarray(x, dtype=float), np.asarray(f, dtype=float)
    denom = float(np.dot(x, x))
    if denom <= 0.0:
        return math.inf, 0.0
    slope = float(np.dot(x, f)) / denom
    return slope, _r_squared(f, slope * x)


def _r_squared(f: np.ndarray, predicted: np.ndarray) -> float:
    """1 - SS_res / SS_tot about the mean of ``f`` (1 when ``f`` is constant)."""
    ss_res = float(np.sum((f - predicted) ** 2))
    ss_tot = float(np.sum((f - f.mean()) ** 2))
    return (1.0 - ss_res / ss_tot) if ss_tot > 0 else 1.0


def _hold_force(backend: GraspBackend, force_n: float, cfg: ProbeSettings) -> list[Sensors]:
    backend.squeeze_force(force_n, cfg.ramp_s)
    if cfg.ramp_s > 0:
        backend.advance(cfg.ramp_s)
    return _sample(backend, cfg.settle_s, cfg.samples)[cfg.samples // 2 :]


def measure_deformability(
    backend: GraspBackend,
    spec: ObjectSpec,
    settings: ProbeSettings | None = None,
    lattice: Lattice | None = None,
) -> list[DeformabilityResult]:
    """The paper's deformability procedure, one result per batch copy.

    Light touch at ``touch_force_n`` fixes the reference gap; each known force in turn is
    held and the gap read; D is the least-squares slope of (f - f_touch) against x
    (:func:`fit_line`).
    """
    cfg = settings or ProbeSettings()
    rest = backend.reset(spec, lattice)
    # The scale is read over a window: an object still rocking on its support (a ball on
    # one lattice particle) loads it unevenly, but its mean is the weight.
    weighing = _sample(backend, cfg.weigh_s, cfg.samples) if cfg.weigh_s > 0 else [rest]
    weight = np.mean([s.ground_force_n for s in weighing], axis=0)
    _close_to_touch(backend, weighing[-1], cfg.approach_rate_m_s)
    touch = _hold_force(backend, cfg.touch_force_n, cfg)
    gap0 = np.mean([s.palm_gap_m for s in touch], axis=0)
    f0 = np.mean([s.squeeze_force_n for s in touch], axis=0)
    xs, fs = [], []
    for force in cfg.forces_n:
        held = _hold_force(backend, force, cfg)
        xs.append(gap0 - np.mean([s.palm_gap_m for s in held], axis=0))
        fs.append(np.mean([s.squeeze_force_n for s in held], axis=0))
    xs_arr, sensed = np.array(xs).T, np.array(fs).T
    known = np.asarray(cfg.forces_n) - cfg.touch_force_n
    results = []
    for i in range(backend.batch_size):
        d, _, r2 = fit_line(xs_arr[i], known)
        results.append(
            DeformabilityResult(
                deformability_n_per_m=d,
                r_squared=r2,
                forces_n=known.copy(),
                displacements_m=xs_arr[i],
                sensed_forces_n=sensed[i],
                touch_gap_m=float(gap0[i]),
                sensed_touch_force_n=float(f0[i]),
                weight_n=float(weight[i]),
                extent_m=rest.bbox_max_m[i] - rest.bbox_min_m[i],
            )
        )
    return results


@dataclass(frozen=True)
class DampingResult:
    """The fit f_damped = mu·v through the origin, with its points."""

    damping_n_s_per_m: float
    r_squared: float
    rates_m_s: np.ndarray
    damped_forces_n: np.ndarray
    displacements_m: np.ndarray


def measure_damping(
    backend: GraspBackend,
    spec: ObjectSpec,
    settings: ProbeSettings | None = None,
    lattice: Lattice | None = None,
) -> list[DampingResult]:
    """The paper's damping procedure, one result per batch copy.

    For each pair (x_i, v_i): from the touch gap, close the gap by x_i at speed v_i; the
    force just before arriving is spring + damper, the force after holding x_i is the spring
    part alone; their difference is f_damped, fitted as mu·v.
    """
    cfg = settings or ProbeSettings()
    rest = backend.reset(spec, lattice)
    _close_to_touch(backend, rest, cfg.approach_rate_m_s)
    touch = _hold_force(backend, cfg.touch_force_n, cfg)
    gap0 = np.mean([s.palm_gap_m for s in touch], axis=0)
    f0 = np.mean([s.squeeze_force_n for s in touch], axis=0)
    damped, reached = [], []
    for x, v in zip(cfg.damping_displacements_m, cfg.damping_rates_m_s, strict=True):
        backend.squeeze_gap(gap0, v)  # back to the touch reference before each approach
        backend.advance(cfg.settle_s)
        backend.squeeze_gap(gap0 - x, v)
        moving = _sample(backend, x / v, cfg.samples)
        # The reading before last is still on the constant-speed ramp: spring + damper.
        f_moving = moving[-2].squeeze_force_n
        x_then = gap0 - moving[-2].palm_gap_m
        held = _sample(backend, cfg.settle_s, cfg.samples)[cfg.samples // 2 :]
        f_held = np.mean([s.squeeze_force_n for s in held], axis=0)
        x_held = gap0 - np.mean([s.palm_gap_m for s in held], axis=0)
        # Linear spring through the touch point: its part of the moving force at x_then.
        slope = np.divide(f_held - f0, x_held, out=np.zeros_like(x_held), where=x_held > 0)
        spring_then = f0 + slope * x_then
        damped.append(f_moving - spring_then)
        reached.append(x_held)
    rates = np.asarray(cfg.damping_rates_m_s, dtype=float)
    damped_arr, reached_arr = np.array(damped).T, np.array(reached).T
    results = []
    for i in range(backend.batch_size):
        mu, r2 = fit_through_origin(rates, damped_arr[i])
        results.append(DampingResult(max(mu, 0.0), r2, rates.copy(), damped_arr[i],
                                     reached_arr[i]))
    return results


# -- the oracle: iterative lifting --------------------------------------------------------
@dataclass(frozen=True)
class OracleSettings:
    """How :func:`min_grasp_force` brackets and bisects."""

    start_fraction: float = 0.6
    """First force as a fraction of the Coulomb estimate m(g + a_max)/(2 mu)."""
    growth: float = 1.3
    """Geometric growth of the force until a trial succeeds."""
    max_force_n: float = 100.0
    """Give up (infeasible) when no force up to this lifts the object."""
    tol: float = 0.02
    """Relative bracket width at which bisection stops."""

    def __post_init__(self) -> None:
        _validate(self, {"start_fraction": _POS, "growth": (1.0, math.inf, False, False),
                         "max_force_n": _POS, "tol": (0.0, 1.0, False, False)})


@dataclass(frozen=True)
class OracleResult:
    """The minimum grasp force F* and the trials that found it."""

    force_n: float
    """Smallest force that lifted the object (the bracket's upper end); inf if infeasible."""
    palm_travel_m: float
    """Palm travel at ``force_n``."""
    feasible: bool
    monotone: bool
    """False when some failure lay above some success (outcomes not monotone in force)."""
    lower_force_n: float
    """Largest force that failed below ``force_n`` (the bracket's lower end)."""
    trials: list[GraspOutcome] = field(default_factory=list)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["trials"] = [asdict(t) for t in self.trials]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> OracleResult:
        return cls(**{**d, "trials": [GraspOutcome(**t) for t in d["trials"]]})


def coulomb_force_n(spec: ObjectSpec, accel_m_s2: float = 0.0, friction: float | None = None,
                    gravity_m_s2: float = GRAVITY_M_S2) -> float:
    """Rigid two-palm Coulomb estimate m(g + a)/(2 mu): each palm carries half the load."""
    mu = spec.friction if friction is None else friction
    return spec.mass_kg * (gravity_m_s2 + accel_m_s2) / (2.0 * mu)


def _cache_path(cache_dir: Path, backend: GraspBackend, spec: ObjectSpec, *parts: object) -> Path:
    key = getattr(backend, "cache_key", None)
    backend_key = key() if callable(key) else type(backend).__name__
    text = json.dumps([spec.content_hash(), backend_key, *map(repr, parts)], sort_keys=True)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    return cache_dir / f"{spec.content_hash()}-{digest}.json"


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write via a temporary file in the same folder and rename: never a half-written file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    """:func:`atomic_write_bytes` of ``text`` encoded as UTF-8."""
    atomic_write_bytes(path, text.encode())


def _run_batch(backend: GraspBackend, spec: ObjectSpec, forces: list[float],
               trial: TrialSettings, lattice: Lattice | None) -> list[GraspOutcome]:
    """Try ``forces`` in passes of ``batch_size``; a diverged pass counts as crushing."""
    out: list[GraspOutcome] = []
    b = backend.batch_size
    for start in range(0, len(forces), b):
        chunk = forces[start : start + b]
        padded = chunk + [chunk[-1]] * (b - len(chunk))
        try:
            res = grasp_trial(backend, spec, np.asarray(padded), "force", trial, lattice)
        except SimulationDiverged:
            res = [GraspOutcome("crushed", f, "force", math.nan, math.nan, 0.0, math.inf,
                                0.0, 0.0) for f in padded]
        out.extend(res[: len(chunk)])
    return out


def min_grasp_force(
    backend: GraspBackend,
    spec: ObjectSpec,
    tol: float | None = None,
    trial: TrialSettings | None = None,
    settings: OracleSettings | None = None,
    lattice: Lattice | None = None,
    cache_dir: str | Path | None = None,
) -> OracleResult:
    """The paper's iterative lifting: the smallest squeeze force that lifts ``spec``.

    Raise the force geometrically from ``start_fraction`` of the Coulomb estimate until a
    trial succeeds, then narrow [last failure, first success] until its relative width is
    below ``tol``. A batched backend tries ``batch_size`` forces per pass: geometric steps
    at once, then ``batch_size`` evenly spaced interior points per pass (multisection).
    With ``cache_dir`` the result is stored under the spec's content hash and the physics
    settings, and read back on the next call.
    """
    trial = trial or TrialSettings()
    cfg = settings or OracleSettings()
    if tol is not None:
        cfg = replace(cfg, tol=tol)
    cache = None
    if cache_dir is not None:
        alpha = None if lattice is None else lattice.alpha_m
        cache = _cache_path(Path(cache_dir), backend, spec, trial, cfg, alpha)
        if cache.is_file():
            return OracleResult.from_dict(json.loads(cache.read_text()))
    b = backend.batch_size
    force = cfg.start_fraction * coulomb_force_n(spec, trial.lift_peak_accel_m_s2())
    trials: list[GraspOutcome] = []
    lo, hi = 0.0, math.inf
    while math.isinf(hi) and force <= cfg.max_force_n:
        forces = [min(force * cfg.growth**i, cfg.max_force_n) for i in range(b)]
        forces = sorted(set(forces))
        results = _run_batch(backend, spec, forces, trial, lattice)
        trials += results
        wins = [r.command for r in results if r.success]
        if wins:
            hi = min(wins)
            below = [r.command for r in results if r.command < hi]
            lo = max(below) if below else lo
        else:
            lo = max(forces)
            if any(r.crushed for r in results) or lo >= cfg.max_force_n:
                break
            force = forces[-1] * cfg.growth
    if math.isinf(hi):
        return _finish(cache, OracleResult(math.inf, math.nan, False, True, lo, trials))
    if lo == 0.0:  # the very first force lifted: find a failure below it
        lo = hi
        while lo > 0:
            lo /= cfg.growth
            results = _run_batch(backend, spec, [lo], trial, lattice)
            trials += results
            if not results[0].success:
                break
            hi = lo
    while (hi - lo) / hi > cfg.tol:
        forces = [lo + (hi - lo) * (i + 1) / (b + 1) for i in range(b)]
        results = _run_batch(backend, spec, forces, trial, lattice)
        trials += results
        wins = [r.command for r in results if r.success]
        new_hi = min(wins) if wins else hi
        fails = [r.command for r in results if not r.success and r.command < new_hi]
        lo, hi = (max(fails) if fails else lo), new_hi
    best = min((t for t in trials if t.success and t.command == hi), key=lambda t: t.command)
    monotone = not any(
        (not t.success) and t.command > s.command for t in trials for s in trials if s.success
    )
    return _finish(cache, OracleResult(hi, best.palm_travel_m, True, monotone, lo, trials))


def _finish(cache: Path | None, result: OracleResult) -> OracleResult:
    if cache is not None:
        atomic_write_text(cache, json.dumps(result.to_dict(), indent=1, default=float))
    return result


# -- friction (slip probe) ----------------------------------------------------------------
@dataclass(frozen=True)
class FrictionProbeSettings:
    """A squeeze too light to lift anything with friction below ``max_friction``."""

    max_friction: float = 2.0
    """Largest coefficient the probe can tell: its force is W / (2 * this)."""
    lift_height_m: float = 0.01
    lift_duration_s: float = 0.2
    ramp_s: float = 0.05
    settle_s: float = 0.1
    samples: int = 6
    approach_rate_m_s: float = 0.2

    def __post_init__(self) -> None:
        _validate(self, {"max_friction": _POS, "lift_height_m": _POS, "lift_duration_s": _POS,
                         "ramp_s": _NONNEG, "settle_s": _POS, "samples": (2, 1000, True, True),
                         "approach_rate_m_s": _POS})


def measure_friction(
    backend: GraspBackend,
    spec: ObjectSpec,
    settings: FrictionProbeSettings | None = None,
    lattice: Lattice | None = None,
) -> np.ndarray:
    """Slip probe: mu ≈ (W - N_ground) / (2 F), one estimate per batch copy.

    Squeeze with F = W / (2 mu_max), too little to lift, then raise the lift: the palms
    slide up the object and kinetic friction 2 mu F unloads the scale. W is the scale's own
    reading at rest, so the probe needs nothing a robot would not have.
    """
    cfg = settings or FrictionProbeSettings()
    rest = backend.reset(spec, lattice)
    weight = rest.ground_force_n
    force = weight / (2.0 * cfg.max_friction)
    _close_to_touch(backend, rest, cfg.approach_rate_m_s)
    backend.squeeze_force(force, cfg.ramp_s)
    backend.advance(cfg.ramp_s + cfg.settle_s)
    start = backend.sensors().lift_z_m
    backend.lift_to(start + cfg.lift_height_m, cfg.lift_duration_s)
    # The middle of a minimum-jerk lift moves fastest: sliding there is well developed.
    readings = _sample(backend, cfg.lift_duration_s, cfg.samples)
    middle = readings[cfg.samples // 4 : cfg.samples - cfg.samples // 4]
    ground = np.mean([s.ground_force_n for s in middle], axis=0)
    mu = np.divide(weight - ground, 2.0 * force, out=np.zeros_like(weight), where=force > 0)
    return np.clip(mu, 0.0, cfg.max_friction)
