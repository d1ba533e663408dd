"""The paper's probes of an object on the two-palm rig (section III), against ``GraspBackend``.

- :func:`measure_deformability`: press with known forces, measure x, fit f = D·x (Fig. 5).
- damping: ``softgrasp.envs.rig.damping_probe.measure_damping`` (the force's dependence on closing
speed).
- :func:`measure_friction`: a slip probe, squeezing too lightly to lift.

**D**: the small-strain stiffness of the object alone between rigid gripping plates, in its
rest pose (``softgrasp.envs.model.stiffness``). The probe lifts it (ground friction: +50%), grips it
fast (a balanced lattice topples: -97%), keeps the preload small (softening ~3%/mm) and reads
x on its faces, not the palm gap (contact springs: -3%); ``benchmarks/bench_probe_accuracy.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from softgrasp.envs.model.generic.force_curve import (
    ForceCurve,
    curvature,
    fit_force_curve,
    fit_line,
)
from softgrasp.envs.model.lattice import Lattice
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.base import GraspBackend, Sensors
from softgrasp.envs.rig.trial import close_gap, sample, x_extent
from softgrasp.envs.util.validation import FRACTION, NON_NEGATIVE, POSITIVE, Bounds, validate_fields

# An x face at rest: the particles within this share of the width of the extreme x.
_FACE_BAND = 0.01
# A ladder top that did not compress still gives the curve stage a finite secant D to aim by.
_MIN_COMPRESSION_M = 1e-9


@dataclass(frozen=True)
class ProbeSettings:
    """Deformability probe: grab, lift, known forces, fit checks; damping probe: motions."""

    touch_force_n: float = 0.05
    """Light-touch force that fixes the damping probe's reference gap (x = 0)."""
    forces_n: tuple[float, ...] = (0.5, 0.6, 0.7, 0.8)
    """Known forces, increasing: the first grabs (first estimate); the fitted ladder keeps
    their ratios, starting at the hold force (lifted) or scaled to ``ground_strain``."""
    ramp_s: float = 0.05
    settle_s: float = 0.15
    """Hold at each force (the ladder: plus ``ramp_s``, stepped) before x is read (averaged
    over the second half of the readings)."""
    samples: int = 4
    approach_rate_m_s: float = 0.2
    weigh_s: float = 0.05
    """The damping probe's closing speed to touch; the shortest weighing (scale averaged)."""
    grab_rate_m_s: float = 0.4
    grab_s: float = 0.1
    """Closing speed to touch (grip before a balanced lattice topples, ~0.3 s); grab hold."""
    lift_friction: float = 0.5
    """Palm friction the hold force assumes (families: 0.6, tests: 0.5): W / (2 mu) x margin."""
    hold_margin: float = 1.25
    """Covers the lift's peak acceleration (~13% of g) and a friction a little lower."""
    lift_height_m: float = 0.005
    lift_s: float = 0.15
    max_lift_tries: int = 3
    """A lift step, its duration and the most steps: above a soft object's sag as it hangs."""
    hold_growth: float = 2.0
    """Hold factor after a slid lift step (2: slide once, sliding rolls round objects)."""
    lifted_fraction: float = 0.02
    """A scale reading at most this share of the weight: the object is off the ground."""
    max_lift_strain: float = 0.02
    """Lift only if the hold's predicted compression is within this share of the width."""
    ground_strain: float = 0.02
    """On the ground, the ladder's top force compresses about this share of the width."""
    min_r_squared: float = 0.99
    """A fit below this R² is refused (clean fits: particles > 0.9999, PyBullet > 0.995)."""
    max_curvature: float = 0.25
    """Refused above this :func:`curvature` (ground friction gave 30-200%, clean < 5%)."""
    max_tilt_deg: float = 5.0
    """Refused when the x axis tilted more: other particles meet the plates (not so about x)."""
    max_strain: float = 0.1
    """Refused when the largest compression exceeds this share of the width."""
    max_creep: float = 0.03
    """Refused when x moves within a hold by over this share of its span (clean: < 1%)."""
    max_attempts: int = 2
    """Probes in all: a refused fit is re-probed lifted, settled longer (harder if it slid)."""
    steady_tolerance: float = 0.0
    """0: every ladder hold lasts ``settle_s`` + ``ramp_s`` (the exact schedule). Above 0 a
    hold ends as soon as x and the sensed force each moved by less than this share of their
    value over the last two intervals of ``steady_interval_s``, after ``min_steady_s``; its
    last two readings are averaged (the fast schedule, ``softgrasp.envs.schedule``)."""
    steady_interval_s: float = 0.01
    min_steady_s: float = 0.03
    curve_strain: float = 0.0
    """0: the paper's probe, one line. Above 0, after the fitted ladder the probe presses on
    in ``curve_points`` steps, aimed at this share of the width at the fitted D (a
    stiffening object compresses less), each at most ``curve_max_force_n``, and reads two
    slopes from every point (``softgrasp.envs.model.generic.force_curve``)."""
    curve_points: int = 6
    curve_max_force_n: float = 50.0

    def __post_init__(self) -> None:
        validate_fields(self, {
            "touch_force_n": POSITIVE, "ramp_s": NON_NEGATIVE, "settle_s": POSITIVE,
            "samples": Bounds(1, 1000, integer=True), "approach_rate_m_s": POSITIVE,
            "weigh_s": NON_NEGATIVE, "grab_rate_m_s": POSITIVE, "grab_s": POSITIVE,
            "lift_friction": Bounds(0.0, 2.0, False, True), "hold_margin": Bounds(1.0, 10.0),
            "lift_height_m": Bounds(0.0, 0.1, False, True), "lift_s": POSITIVE,
            "max_lift_tries": Bounds(0, 20, integer=True), "hold_growth": Bounds(1.0, 10.0),
            "lifted_fraction": FRACTION, "max_lift_strain": FRACTION,
            "ground_strain": FRACTION, "min_r_squared": Bounds(0.0, 1.0),
            "max_curvature": POSITIVE, "max_tilt_deg": Bounds(0.0, 90.0, False),
            "max_strain": FRACTION, "max_attempts": Bounds(1, 10, integer=True),
            "max_creep": POSITIVE, "steady_tolerance": Bounds(0.0, 0.1),
            "steady_interval_s": POSITIVE, "min_steady_s": NON_NEGATIVE,
            "curve_strain": Bounds(0.0, 0.3), "curve_points": Bounds(2, 50, integer=True),
            "curve_max_force_n": POSITIVE,
        })
        if not self.forces_n or any(not f > self.touch_force_n for f in self.forces_n) or (
                np.any(np.diff(self.forces_n) <= 0)):
            raise ValueError(f"ProbeSettings.forces_n={self.forces_n!r} must be non-empty,"
                             f" increasing and each above touch_force_n={self.touch_force_n}")


@dataclass(frozen=True)
class DeformabilityResult:
    """The fit f = D·x + f_0 (:func:`fit_line`), its points (Fig. 5) and its check."""

    deformability_n_per_m: float
    r_squared: float
    forces_n: np.ndarray
    """Known squeeze force at each fitted point, N (the ladder)."""
    displacements_m: np.ndarray
    """The object's compression x: its x faces' distance at rest minus at that force, m."""
    sensed_forces_n: np.ndarray
    """Palm force the sensors read at each point (mean of both palms), N."""
    touch_gap_m: float
    sensed_touch_force_n: float
    weight_n: float
    """Gap at first touch (the rest x-extent), palm force sensed at the grab, weight (scale)."""
    extent_m: np.ndarray
    """The object's bounding-box extents (x, y, z) at rest, as a camera would give them."""
    fit_ok: bool = True
    """Passed :func:`check_fit`, the lift held, no tilt; else ``reason`` says each failure."""
    reason: str = ""
    lifted: bool = False
    hold_force_n: float = math.nan
    """Whether the points were taken off the ground, and the force that lifted it, N (NaN)."""
    curvature: float = 0.0
    attempts: int = 1
    palm_displacements_m: np.ndarray | None = None
    """The palms' compression touch gap - gap, m: x plus the palms' contact springs."""
    curve: ForceCurve | None = None
    """The two slopes over the ladder and the curve stage (None: ``curve_strain`` 0)."""


def check_fit(x: np.ndarray, f: np.ndarray, settings: ProbeSettings | None = None,
              width_m: float = math.inf) -> tuple[bool, str, float, float, float]:
    """Fit f = D·x + f_0, judge it: (ok, reason, D, R², curvature). Refused: slope not > 0,
    R², :func:`curvature` or compression (over ``width_m``) out of bounds; ``reason`` says."""
    cfg = settings or ProbeSettings()
    x, f = np.asarray(x, dtype=float), np.asarray(f, dtype=float)
    (d, _, r2), bend, why = fit_line(x, f), curvature(x, f), []
    if not (math.isfinite(d) and d > 0):
        why.append(f"no positive slope (D = {d:.4g})")
    if r2 < cfg.min_r_squared:
        why.append(f"R² {r2:.4f} < {cfg.min_r_squared}")
    if bend > cfg.max_curvature:
        why.append(f"curved: the halves' slopes differ by {bend:.0%} > {cfg.max_curvature:.0%}")
    if np.max(x, initial=0.0) > cfg.max_strain * width_m:
        why.append(f"compressed {np.max(x) / width_m:.1%} of the width > {cfg.max_strain:.0%}")
    return not why, "; ".join(why), d, r2, bend


def _hold_force(backend: GraspBackend, force_n, cfg: ProbeSettings,
                settle_s: float | None = None) -> list[Sensors]:
    backend.squeeze_force(force_n, cfg.ramp_s)
    if cfg.ramp_s > 0:
        backend.advance(cfg.ramp_s)
    return sample(backend, settle_s or cfg.settle_s, cfg.samples)[cfg.samples // 2 :]


def _mean(readings: list[Sensors], name: str) -> np.ndarray:
    return np.mean([getattr(s, name) for s in readings], axis=0)


def _lift(backend: GraspBackend, command: np.ndarray, todo: np.ndarray, lift_z: np.ndarray,
          weight: np.ndarray, cfg: ProbeSettings) -> np.ndarray:
    """Squeeze at ``command``, lift the ``todo`` copies by steps until off the ground; undo a
    step the object did not follow (palms slid), growing its ``command`` (both updated)."""
    backend.squeeze_force(command, cfg.ramp_s)
    backend.advance(cfg.ramp_s + cfg.grab_s / 2)
    off = np.zeros_like(todo)
    for _ in range(cfg.max_lift_tries):
        if not (step := todo & ~off).any():
            break
        before = backend.sensors().centroid_m[:, 2]
        lift_z += np.where(step, cfg.lift_height_m, 0.0)
        backend.lift_to(lift_z, cfg.lift_s)
        backend.advance(cfg.lift_s)
        now = sample(backend, cfg.grab_s / 2, 2)
        off = todo & (np.max([h.ground_force_n for h in now], axis=0) <= cfg.lifted_fraction
                      * weight)
        slid = step & ~off & (now[-1].centroid_m[:, 2] - before < 0.5 * cfg.lift_height_m)
        if slid.any():  # back down (sliding palms roll a round object), then harder
            lift_z -= np.where(slid, cfg.lift_height_m, 0.0)
            backend.lift_to(lift_z, cfg.lift_s)
            backend.advance(cfg.lift_s)
            command *= np.where(slid, cfg.hold_growth, 1.0)
            backend.squeeze_force(command, cfg.ramp_s)
            backend.advance(cfg.ramp_s)
    return off


def _tilt_deg(rest_m: np.ndarray, points_m: np.ndarray) -> np.ndarray:
    """(B,) degrees between the x axis now and at rest, by the best-fit rotation (Kabsch)."""
    a, p = (q - q.mean(axis=1, keepdims=True) for q in (rest_m, points_m))
    u, _, vt = np.linalg.svd(np.einsum("bni,bnj->bij", a, p))
    rot = np.einsum("bji,bkj->bik", vt, u)  # p ≈ R a (a reflection would only flip signs)
    return np.degrees(np.arccos(np.clip(np.abs(rot[:, 0, 0]), -1.0, 1.0)))


def _faces_span(points_m: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(B,) mean x of the +x face particles minus that of the -x ones (``faces``: (2, B, N))."""
    x = points_m[:, :, 0]
    return np.sum(x * faces[1], 1) / faces[1].sum(1) - np.sum(x * faces[0], 1) / faces[0].sum(1)


def _ladder(backend: GraspBackend, ladder: np.ndarray, width: np.ndarray, faces: np.ndarray,
            span0: np.ndarray, settle_s: float, cfg: ProbeSettings) -> tuple[np.ndarray, ...]:
    """Hold each column of the (B, n) ``ladder``: the object's compressions (span0 - its
    faces' span), the palms' (their gap), the sensed forces, all (B, n); top scale, creep."""
    rows, n = [], 2 * cfg.samples  # readings per hold: the second half is averaged
    ground, creep = np.zeros(len(width)), np.zeros(len(width))
    for j in range(ladder.shape[1]):
        backend.squeeze_force(ladder[:, j], 0.0)  # a step: a ramp may start at 0 (Bullet)
        if cfg.steady_tolerance > 0.0:
            held = _steady_hold(backend, faces, span0, settle_s + cfg.ramp_s, cfg)
        else:
            held = [(backend.advance((settle_s + cfg.ramp_s) / n), _faces_span(
                backend.positions_m(), faces)) for _ in range(n)][n // 2 :]
        rows.append([span0 - np.mean([h[1] for h in held], axis=0),
                     width - np.mean([h[0].palm_gap_m for h in held], axis=0),
                     np.mean([h[0].squeeze_force_n for h in held], axis=0)])
        ground = np.maximum(ground, np.max([h[0].ground_force_n for h in held], axis=0))
        half = len(held) // 2
        q = [np.mean([h[1] for h in part], axis=0) for part in (held[:half], held[half:])]
        creep = np.maximum(creep, np.abs(q[1] - q[0]))  # x still moving within the hold
    return (*np.transpose(np.array(rows), (1, 2, 0)), ground, creep)


def _steady_hold(backend: GraspBackend, faces: np.ndarray, span0: np.ndarray,
                 longest_s: float, cfg: ProbeSettings) -> list[tuple[Sensors, np.ndarray]]:
    """One ladder hold that ends when steady (``ProbeSettings.steady_tolerance``), at the
    latest after ``longest_s``: its last two (sensors, faces' span) readings."""
    readings: list[tuple[Sensors, np.ndarray]] = []
    t, tol = 0.0, cfg.steady_tolerance
    while t < longest_s * (1.0 - 1e-9):
        step = min(cfg.steady_interval_s, longest_s - t)
        readings.append((backend.advance(step), _faces_span(backend.positions_m(), faces)))
        t += step
        if t >= cfg.min_steady_s and len(readings) >= 3:
            x = np.array([span0 - r[1] for r in readings[-3:]])
            f = np.array([r[0].squeeze_force_n for r in readings[-3:]])
            if all(np.all(np.abs(np.diff(v, axis=0)) <= tol * np.abs(v[-1])) for v in (x, f)):
                break
    return readings[-2:]


def measure_deformability(
    backend: GraspBackend,
    spec: ObjectSpec,
    settings: ProbeSettings | None = None,
    lattice: Lattice | None = None,
) -> list[DeformabilityResult]:
    """The deformability procedure, one result per batch copy (see the module docstring).

    Close fast, weighing; grab at ``forces_n[0]`` (estimate D_1). Lift at H = W / (2
    ``lift_friction``) x ``hold_margin``, the ladder ``forces_n`` scaled to start at H, unless
    H / D_1 exceeds ``max_lift_strain`` of the width: then gripped on the ground, its top
    compressing ``ground_strain``. Refused fits are re-probed lifted."""
    cfg = settings or ProbeSettings()
    rest = backend.reset(spec, lattice)
    rest_pts, b = backend.positions_m(), backend.batch_size
    width, extent = x_extent(rest), rest.bbox_max_m - rest.bbox_min_m
    rx, band = rest_pts[:, :, 0], _FACE_BAND * width[:, None]  # the particles of each x face
    faces = np.stack([rx <= rx.min(1, keepdims=True) + band, rx >= rx.max(1, keepdims=True) - band])
    span0 = _faces_span(rest_pts, faces)
    weigh = max(close_gap(backend, rest, width, cfg.grab_rate_m_s), cfg.weigh_s)
    weight = _mean(sample(backend, weigh, cfg.samples) if weigh > 0 else [rest], "ground_force_n")
    command = np.full(b, float(cfg.forces_n[0]))
    grab = _hold_force(backend, command, cfg, cfg.grab_s)
    x_grab = span0 - _faces_span(backend.positions_m(), faces)
    d_first = np.divide(command, x_grab, out=np.full(b, np.inf), where=x_grab > 0)
    hold = np.maximum(weight / (2.0 * cfg.lift_friction) * cfg.hold_margin, command)
    lift = hold / d_first <= cfg.max_lift_strain * width
    ratios = np.asarray(cfg.forces_n, dtype=float) / cfg.forces_n[0]
    lift_z, off, tries = np.zeros(b), np.zeros(b, dtype=bool), [[] for _ in range(b)]
    for k in range(cfg.max_attempts):
        if k > 0:  # the re-probe: all lifted; held harder where the lift did not hold
            slid = np.array([lift[i] and "not lifted" in tries[i][-1]["reason"] for i in range(b)])
            hold, lift = np.where(slid, hold * cfg.hold_growth, hold), np.ones(b, dtype=bool)
        if (todo := lift & ~off).any():
            command = np.where(todo, hold, command)
            off |= _lift(backend, command, todo, lift_z, weight, cfg)
            hold = np.where(todo, command, hold)
        base = np.where(lift, hold, d_first * cfg.ground_strain * width / ratios[-1])
        ladder = base[:, None] * ratios[None, :]
        xs, gaps, sensed, ground, creep = _ladder(backend, ladder, width, faces, span0,
                                                  cfg.settle_s * (1 + k), cfg)
        command, tilt = ladder[:, -1], _tilt_deg(rest_pts, backend.positions_m())
        for i in range(b):
            _, why, d, r2, bend = check_fit(xs[i], ladder[i], cfg, float(width[i]))
            if lift[i] and ground[i] > cfg.lifted_fraction * weight[i]:
                why += f"; not lifted: the ground carries {ground[i] / weight[i]:.0%} of W"
            if tilt[i] > cfg.max_tilt_deg:
                why += f"; tilted: its x axis turned {tilt[i]:.0f} deg"
            if creep[i] > cfg.max_creep * abs(xs[i][-1] - xs[i][0]):
                why += "; creeping: x still moved within a hold (sliding or rolling)"
            lifted, why = bool(lift[i] and off[i]), why.strip("; ")
            tries[i].append(dict(
                deformability_n_per_m=d, r_squared=r2, forces_n=ladder[i], displacements_m=xs[i],
                palm_displacements_m=gaps[i], sensed_forces_n=sensed[i], fit_ok=not why, reason=why,
                lifted=lifted, curvature=bend, hold_force_n=float(hold[i]) if lifted else math.nan))
        if all(any(t["fit_ok"] for t in ti) for ti in tries):
            break
    curves = _curve_stage(backend, ladder, xs, tries, width, faces, span0, cfg)
    sensed_grab, out = _mean(grab, "squeeze_force_n"), []
    for i, ti in enumerate(tries):  # the first accepted attempt, else the best R²
        best = next((t for t in ti if t["fit_ok"]), None) or max(
            ti, key=lambda t: t["r_squared"] if math.isfinite(t["r_squared"]) else -1.0)
        out.append(DeformabilityResult(**best, touch_gap_m=float(width[i]), weight_n=float(
            weight[i]), sensed_touch_force_n=float(sensed_grab[i]), extent_m=extent[i],
            attempts=len(ti), curve=curves[i]))
    return out


def _curve_stage(backend: GraspBackend, ladder: np.ndarray, xs: np.ndarray, tries: list,
                 width: np.ndarray, faces: np.ndarray, span0: np.ndarray, cfg: ProbeSettings
                 ) -> list[ForceCurve | None]:
    """From the last ladder's top, press on towards ``curve_strain`` (``ProbeSettings``) and
    fit two slopes to that ladder's points and these; Nones when the stage is off."""
    if cfg.curve_strain <= 0.0:
        return [None] * len(width)
    d = np.array([next((t for t in ti if t["fit_ok"]), ti[-1])["deformability_n_per_m"]
                  for ti in tries])
    secant = ladder[:, -1] / np.maximum(xs[:, -1], _MIN_COMPRESSION_M)
    d = np.where(np.isfinite(d) & (d > 0), d, secant)
    reach = np.maximum(cfg.curve_strain * width - xs[:, -1], 0.0)
    steps = np.arange(1, cfg.curve_points + 1) / cfg.curve_points
    forces = np.minimum(ladder[:, -1:] + (d * reach)[:, None] * steps[None, :],
                        cfg.curve_max_force_n)
    forces = np.maximum.accumulate(np.maximum(forces, ladder[:, -1:]), axis=1)
    more = _ladder(backend, forces, width, faces, span0, cfg.settle_s, cfg)[0]
    x_all, f_all = np.hstack([xs, more]), np.hstack([ladder, forces])
    out: list[ForceCurve | None] = []
    for i in range(len(width)):
        try:
            out.append(fit_force_curve(x_all[i], f_all[i]))
        except ValueError:  # no spread of compressions (a probe that failed to press)
            out.append(None)
    return out


# -- friction (slip probe) ----------------------------------------------------------------
@dataclass(frozen=True)
class FrictionProbeSettings:
    """A squeeze too light to lift anything with friction below ``max_friction``, then a slow
    lift: the palms slide up the object. Defaults chosen on train_friction objects only
    (``benchmarks/bench_friction_probe.py``)."""

    max_friction: float = 1.25
    """Largest coefficient the probe can tell: its force is W / (2 * this). Lower (a firmer
    squeeze) kept round objects from rocking between the palms; every family's friction
    lies below it."""
    lift_height_m: float = 0.01
    lift_duration_s: float = 0.8
    """A slow slide: a fast one set soft objects bouncing (lost contact, wrong readings)."""
    ramp_s: float = 0.05
    settle_s: float = 0.1
    samples: int = 40
    """Readings over the lift; the first quarter (sliding not yet developed) is skipped."""
    approach_rate_m_s: float = 0.2
    weigh_s: float = 0.05
    weigh_samples: int = 4
    """The shortest weighing while the palms approach, and its scale readings (averaged)."""
    force_tolerance: float = 0.05
    """A reading counts only while each palm's sensed force is within this share of the
    squeeze (contact kept, not bouncing)."""
    min_ground_fraction: float = 0.05
    """... and while the ground still carries this share of W (the object still sits on it)."""

    def __post_init__(self) -> None:
        validate_fields(self, {
            "max_friction": POSITIVE, "lift_height_m": POSITIVE, "lift_duration_s": POSITIVE,
            "ramp_s": NON_NEGATIVE, "settle_s": POSITIVE,
            "samples": Bounds(4, 1000, integer=True), "approach_rate_m_s": POSITIVE,
            "force_tolerance": POSITIVE, "min_ground_fraction": Bounds(0.0, 1.0),
            "weigh_s": NON_NEGATIVE, "weigh_samples": Bounds(1, 1000, integer=True),
        })


def measure_friction(
    backend: GraspBackend,
    spec: ObjectSpec,
    settings: FrictionProbeSettings | None = None,
    lattice: Lattice | None = None,
) -> np.ndarray:
    """Slip probe: mu = (W - N_ground) / (F_0 + F_1), one estimate per batch copy.

    Weigh it on the scale as the palms approach, squeeze with F = W / (2 mu_max), too little
    to lift, then raise the lift slowly: the palms
    slide up the object and kinetic friction mu (F_0 + F_1) unloads the scale. Each reading
    uses the palm forces the sensors give at that moment; the estimate is the median over the
    readings with contact kept (``force_tolerance``) and the object still on the ground, or
    over all sliding readings when none qualifies. W is the scale's own reading, so
    the probe needs nothing a robot would not have.
    """
    cfg = settings or FrictionProbeSettings()
    rest = backend.reset(spec, lattice)
    # Weighed on the scale while the palms approach: a soft object's rest reading alone can
    # be far from its weight (still settling).
    approach = max(close_gap(backend, rest, x_extent(rest), cfg.approach_rate_m_s), cfg.weigh_s)
    weight = _mean(sample(backend, approach, cfg.weigh_samples), "ground_force_n")
    force = weight / (2.0 * cfg.max_friction)
    backend.squeeze_force(force, cfg.ramp_s)
    backend.advance(cfg.ramp_s + cfg.settle_s)
    start = backend.sensors().lift_z_m
    backend.lift_to(start + cfg.lift_height_m, cfg.lift_duration_s)
    sliding = sample(backend, cfg.lift_duration_s, cfg.samples)[cfg.samples // 4:]
    ground = np.array([s.ground_force_n for s in sliding])  # (R, B)
    palms = np.array([s.palm_force_n for s in sliding])  # (R, B, 2)
    total = palms.sum(axis=2)
    mu = np.divide(weight - ground, total, out=np.zeros_like(ground), where=total > 0)
    contact = np.all(np.abs(palms - force[None, :, None]) <= cfg.force_tolerance
                     * force[None, :, None], axis=2)
    good = contact & (ground >= cfg.min_ground_fraction * weight)
    out = np.empty(backend.batch_size)
    for i in range(backend.batch_size):
        out[i] = np.median(mu[good[:, i], i] if good[:, i].any() else mu[:, i])
    return np.clip(out, 0.0, cfg.max_friction)
