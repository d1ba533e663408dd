"""The paper's probes of an object on the two-palm rig (section III), against ``GraspBackend``.

- :func:`measure_deformability`: press with known forces, measure the palm displacement,
  fit f = D·x (the data of Fig. 5).
- :func:`measure_damping`: reach known displacements at known rates; the force while moving
  minus the force once held (the spring part) is the damped part; fit mu.
- :func:`measure_friction`: a slip probe, squeezing too lightly to lift.

Displacements are measured on the palm gap: ``x = gap_reference - gap``, the object's
compression between the palms, so D is the object's stiffness between two plates (N/m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from envs.lattice import Lattice
from envs.objects import ObjectSpec
from envs.physics.base import GraspBackend, Sensors
from envs.trial import close_to_touch, sample
from envs.validation import NON_NEGATIVE, POSITIVE, Bounds, check_range, validate_fields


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
        validate_fields(self, {
            "touch_force_n": POSITIVE, "ramp_s": NON_NEGATIVE, "settle_s": POSITIVE,
            "samples": Bounds(1, 1000, integer=True), "approach_rate_m_s": POSITIVE,
            "weigh_s": NON_NEGATIVE,
        })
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
                check_range(f"ProbeSettings.{name}", v, POSITIVE)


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
    return sample(backend, cfg.settle_s, cfg.samples)[cfg.samples // 2 :]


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
    weighing = sample(backend, cfg.weigh_s, cfg.samples) if cfg.weigh_s > 0 else [rest]
    weight = np.mean([s.ground_force_n for s in weighing], axis=0)
    close_to_touch(backend, weighing[-1], cfg.approach_rate_m_s)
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
    close_to_touch(backend, rest, cfg.approach_rate_m_s)
    touch = _hold_force(backend, cfg.touch_force_n, cfg)
    gap0 = np.mean([s.palm_gap_m for s in touch], axis=0)
    f0 = np.mean([s.squeeze_force_n for s in touch], axis=0)
    damped, reached = [], []
    for x, v in zip(cfg.damping_displacements_m, cfg.damping_rates_m_s, strict=True):
        backend.squeeze_gap(gap0, v)  # back to the touch reference before each approach
        backend.advance(cfg.settle_s)
        backend.squeeze_gap(gap0 - x, v)
        moving = sample(backend, x / v, cfg.samples)
        # The reading before last is still on the constant-speed ramp: spring + damper.
        f_moving = moving[-2].squeeze_force_n
        x_then = gap0 - moving[-2].palm_gap_m
        held = sample(backend, cfg.settle_s, cfg.samples)[cfg.samples // 2 :]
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
        validate_fields(self, {
            "max_friction": POSITIVE, "lift_height_m": POSITIVE, "lift_duration_s": POSITIVE,
            "ramp_s": NON_NEGATIVE, "settle_s": POSITIVE,
            "samples": Bounds(2, 1000, integer=True), "approach_rate_m_s": POSITIVE,
        })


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
    close_to_touch(backend, rest, cfg.approach_rate_m_s)
    backend.squeeze_force(force, cfg.ramp_s)
    backend.advance(cfg.ramp_s + cfg.settle_s)
    start = backend.sensors().lift_z_m
    backend.lift_to(start + cfg.lift_height_m, cfg.lift_duration_s)
    # The middle of a minimum-jerk lift moves fastest: sliding there is well developed.
    readings = sample(backend, cfg.lift_duration_s, cfg.samples)
    middle = readings[cfg.samples // 4 : cfg.samples - cfg.samples // 4]
    ground = np.mean([s.ground_force_n for s in middle], axis=0)
    mu = np.divide(weight - ground, 2.0 * force, out=np.zeros_like(weight), where=force > 0)
    return np.clip(mu, 0.0, cfg.max_friction)
