"""One grasp trial on the two-palm rig: squeeze, lift by h, hold, and say what happened.

Outcomes, judged in this order:

| outcome | when |
|---|---|
| ``diverged`` | the simulation blew up, or ran past ``time_budget_s``; ``error`` says which |
| ``crushed`` | its squeeze strain (a yielding object: damage) passed ``spec.strain_limit``, held |
| ``dropped`` | the object rose less than ``drop_fraction``·h |
| ``slipped`` | it rose, but trails the palms by more than ``slip_tolerance_m`` |
| ``success`` | it rose with the palms and was held |

The squeeze strain is :func:`squeeze_strain`, in the object's own frame (a rolling object
is not a squeezed one). "Held": every reading before the lift, and each lift or hold
reading until the object first trails the palms by more than ``slip_tolerance_m``. A grasp
that loses the object lets force-mode palms close on what is left between them: that
strain comes after the loss and makes the outcome ``dropped`` or ``slipped``, never ``crushed``.
An object with a ``yield_strain`` (``envs/model/generic/spring_laws.py``) is damaged, not
strained, past its limit. With ``release_settle_s`` > 0, after the hold the palms lower it
back to where the lift began, open to their start gap and let it settle that long:
``crushed`` judges the squeeze strain it keeps then (``residual_strain``, the permanent
flattening a lab measures after the grasp), that of its mean shape over the settle's second
half. A squeeze may strain it far more and leave no damage. ``permanent_strain``, reported
beside it, is the largest permanent change of a spring's rest length (the local bruise). With
``release_settle_s`` = 0 (the default, the registered envs' rule), or for a caller that goes
on with the grasp (the shake test, ``release=False``), nothing is released and
``permanent_strain`` at the end of the hold is the damage judged.

Early exit: a copy is *decided*, and its readings stop counting, as soon as its outcome
can no longer change; the trial ends when every copy is decided (for a batch of one, at
once). Crushed: its held strain passed ``spec.strain_limit`` (a running maximum: exact).
It is checked after the squeeze settles, so ``steady_force_n`` and ``palm_travel_m`` are
always the full squeeze's. Dropped: it trails the palms by more than
``(1 - drop_fraction) h + slip_tolerance_m``, so it would have to climb back up the palms
by more than the slip tolerance to end anything but dropped. For a decided copy
``lift_height_m``, ``max_strain``, ``held_strain`` (crushed only) and ``sim_time_s`` are
those of the reading that decided it (a crush decided before the lift: risen 0); the
outcome, command, steady force and palm travel are what the full trial gives. A pass that
would have diverged only after every copy was decided now reports the decided outcomes.

Written against ``GraspBackend`` only. Also home of the rig motions that the probes share
(``sample``, ``close_gap``, ``close_to_touch``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from softgrasp.envs.model.lattice import Lattice
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.base import (
    CarryBackend,
    GraspBackend,
    Sensors,
    SimulationDiverged,
    lift_peak_accel_m_s2,
)
from softgrasp.envs.util import time_budget
from softgrasp.envs.util.validation import FRACTION, NON_NEGATIVE, POSITIVE, Bounds, validate_fields

OUTCOMES = ("success", "slipped", "dropped", "crushed", "diverged")
CONTROL_MODES = ("force", "displacement")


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
    release_settle_s: float = 0.0
    """An object that yields, above 0: after the hold it is lowered and released, and settles
    this long before its damage is read (the module docstring). 0, the registered envs'
    rule: its damage is read at the end of the hold."""
    lift_weight_scale: float = 1.0
    """From the lift's start the object's weight is this many times its own (the gravity
    scale of ``set_inertial_load``; the inertia stays the object's). Above 1 a trial must
    hold more than the object: the SB3 agent's training margin
    (``SB3Settings.train_weight_margin``). Every scored trial keeps 1."""
    # repr=False: a budget changes no outcome that finishes in time, so it stays out of the
    # label cache's keys (made of reprs) and a cache survives a changed budget.
    time_budget_s: float = field(default=120.0, repr=False)
    """Wall time one trial may take, s (a pass of a batch counts as one trial); past it the
    trial stops and is ``diverged``, its ``error`` saying so. A particle trial takes well
    under 1 s, a Bullet trial of 2000 nodes tens of seconds."""

    def __post_init__(self) -> None:
        validate_fields(self, {
            "squeeze_ramp_s": NON_NEGATIVE, "squeeze_settle_s": POSITIVE,
            "approach_rate_m_s": POSITIVE, "lift_height_m": POSITIVE,
            "lift_duration_s": POSITIVE, "hold_s": NON_NEGATIVE, "slip_tolerance_m": POSITIVE,
            "release_settle_s": NON_NEGATIVE,
            "drop_fraction": FRACTION, "samples": Bounds(1, 1000, integer=True),
            "lift_weight_scale": Bounds(1.0, 10.0), "time_budget_s": POSITIVE,
        })

    def lift_peak_accel_m_s2(self) -> float:
        return lift_peak_accel_m_s2(self.lift_height_m, self.lift_duration_s)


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
    """How far the object's lowest point rose (by the reading that decided it: 'Early exit')."""
    max_strain: float
    """Largest squeeze strain of the object at any reading (:func:`squeeze_strain`)."""
    wall_time_s: float
    sim_time_s: float
    held_strain: float = math.nan
    """Largest squeeze strain while the object was held (what ``crushed`` judges)."""
    permanent_strain: float | None = None
    """Of an object that yields: the largest permanent change of a spring's rest length over
    that length, after the release; None for one that does not (NaN would make equal
    outcomes unequal)."""
    residual_strain: float | None = None
    """Of an object that yields: the squeeze strain it keeps after release and settle, what
    ``crushed`` judges instead of the held strain; None for one that does not, or when the
    trial did not release it."""
    error: str | None = None
    """The divergence message of a ``diverged`` trial."""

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

    @property
    def diverged(self) -> bool:
        return self.outcome == "diverged"


def sample(backend: GraspBackend, duration_s: float, samples: int) -> list[Sensors]:
    return [backend.advance(duration_s / samples) for _ in range(samples)]


def x_extent(s: Sensors) -> np.ndarray:
    return s.bbox_max_m[:, 0] - s.bbox_min_m[:, 0]


def squeeze_strain(rest_m: np.ndarray, points_m: np.ndarray) -> np.ndarray:
    """(B,) squeeze strain 1 - x-extent / rest x-extent, measured in the object's own frame.

    The frame is the best-fit rotation of the rest shape onto the present one (Kabsch), so
    an object that rolls or tilts between the palms shows no strain, and one squeezed
    along x shows its compression. ``rest_m`` and ``points_m`` are (B, N, 3) positions.
    """
    a = rest_m - rest_m.mean(axis=1, keepdims=True)
    body = body_frame(rest_m, points_m)
    return 1.0 - np.ptp(body[:, :, 0], axis=1) / np.ptp(a[:, :, 0], axis=1)


def body_frame(rest_m: np.ndarray, points_m: np.ndarray) -> np.ndarray:
    """(B, N, 3) the present shape in the rest shape's frame: centred, and turned back by
    the best-fit rotation of rest onto present (Kabsch)."""
    a = rest_m - rest_m.mean(axis=1, keepdims=True)
    p = points_m - points_m.mean(axis=1, keepdims=True)
    u, _, vt = np.linalg.svd(np.einsum("bni,bnj->bij", a, p))
    # R maps rest to present (p ≈ R a); a reflection is no rotation: flip the last axis.
    flip = np.sign(np.linalg.det(np.einsum("bij,bjk->bik", u, vt)))
    vt[:, 2, :] *= flip[:, None]
    rot = np.einsum("bji,bkj->bik", vt, u)  # V diag(1, 1, flip) U^T
    return np.einsum("bni,bij->bnj", p, rot)  # p @ R


def close_gap(backend: GraspBackend, rest: Sensors, gap_m: np.ndarray, rate_m_s: float) -> float:
    """Command the palms from ``rest``'s gap to ``gap_m`` at ``rate_m_s``; return the time
    the slowest copy needs to get there, s."""
    backend.squeeze_gap(gap_m, rate_m_s)
    return max(float(np.max(rest.palm_gap_m - gap_m)), 0.0) / rate_m_s


def close_to_touch(backend: GraspBackend, rest: Sensors, rate_m_s: float) -> None:
    """Close the open palms to the object's rest width (its bounding box, as a camera sees
    it) at ``rate_m_s``: the squeeze then starts at contact, whatever the force controller's
    own approach speed."""
    backend.advance(close_gap(backend, rest, x_extent(rest), rate_m_s))


def grasp_trial(
    backend: GraspBackend,
    spec: ObjectSpec,
    command: float | np.ndarray,
    control_mode: str = "force",
    settings: TrialSettings | None = None,
    lattice: Lattice | None = None,
    early_exit: bool = True,
    release: bool = True,
) -> list[GraspOutcome]:
    """Squeeze with ``command`` (N, or m of palm travel), lift by h, hold; judge the outcome.

    Returns one outcome per batch copy (``command`` may give one value per copy), judged as
    the module docstring's table says. A divergence ends the pass: every copy of it is
    ``diverged`` (a batched caller retries a copy alone to tell which one blew up).
    ``early_exit=False`` runs every phase to its end even when every copy is decided (for
    benchmarks and tests): the outcomes are the same, all but ``wall_time_s``, unless the
    pass diverges after every copy was decided. ``release=False`` leaves an object that
    yields held at the end (the module docstring).
    """
    if control_mode not in CONTROL_MODES:
        raise ValueError(f"control_mode={control_mode!r} is unknown; allowed: {CONTROL_MODES}")
    cfg = settings or TrialSettings()
    if cfg.lift_weight_scale != 1.0 and not isinstance(backend, CarryBackend):
        raise ValueError(f"lift_weight_scale={cfg.lift_weight_scale!r} needs a CarryBackend"
                         f" (set_inertial_load); {type(backend).__name__} is none")
    b = backend.batch_size
    cmd = np.broadcast_to(np.asarray(command, dtype=float), (b,)).copy()
    if not np.all(np.isfinite(cmd)) or np.any(cmd < 0):
        raise ValueError(f"command={command!r} must be finite and >= 0")
    wall0 = time.perf_counter()
    with time_budget.limit(cfg.time_budget_s, "trial") as budget:
        try:
            return _squeeze_lift_hold(backend, spec, cmd, control_mode, cfg, lattice, wall0,
                                      early_exit, release)
        except SimulationDiverged as exc:
            failure, sim_s = str(exc), exc.time_s
        except time_budget.TimeBudgetExceeded as exc:
            if exc.budget is not budget:
                raise  # an enclosing budget (the label's) ends more than this trial
            failure, sim_s = str(exc), math.nan
    wall = (time.perf_counter() - wall0) / b
    return [GraspOutcome("diverged", float(c), control_mode, math.nan, math.nan, 0.0,
                         math.nan, wall, sim_s, math.nan, error=failure) for c in cmd]


@dataclass
class _Last:
    """Per copy, what its last counted reading said: how many readings it counted, how far
    the object had risen, how far it trailed the palms, and when."""

    readings: np.ndarray
    risen: np.ndarray
    trail: np.ndarray
    time_s: np.ndarray

    def record(self, which: np.ndarray, readings: int, risen: np.ndarray, trail: np.ndarray,
               time_s: float) -> None:
        self.readings[which] = readings
        self.risen[which] = risen[which]
        self.trail[which] = trail[which]
        self.time_s[which] = time_s


def _squeeze_lift_hold(backend: GraspBackend, spec: ObjectSpec, cmd: np.ndarray,
                       control_mode: str, cfg: TrialSettings, lattice: Lattice | None,
                       wall0: float, early_exit: bool = True, release: bool = True
                       ) -> list[GraspOutcome]:
    b = backend.batch_size
    rest = backend.reset(spec, lattice)
    rest_pts = backend.positions_m()
    width0 = x_extent(rest)
    strains: list[np.ndarray] = []

    def reading(duration_s: float) -> Sensors:
        s = backend.advance(duration_s / cfg.samples)
        strains.append(squeeze_strain(rest_pts, backend.positions_m()))
        return s

    def readings(duration_s: float) -> list[Sensors]:
        return [reading(duration_s) for _ in range(cfg.samples)]

    if control_mode == "force":
        close_to_touch(backend, rest, cfg.approach_rate_m_s)
        backend.squeeze_force(cmd, cfg.squeeze_ramp_s)
        approach_s = cfg.squeeze_ramp_s
    else:
        approach_s = close_gap(backend, rest, width0 - 2.0 * cmd, cfg.approach_rate_m_s)
    squeezed = readings(approach_s) if approach_s > 0 else []
    settle = readings(cfg.squeeze_settle_s)
    tail = settle[len(settle) // 2 :]
    steady = np.mean([s.squeeze_force_n for s in tail], axis=0)
    gap = np.mean([s.palm_gap_m for s in tail], axis=0)
    before = settle[-1]
    squeezed += settle
    # Every squeeze reading is held. A copy is decided, and stops counting readings, once
    # its outcome can no longer change (the module docstring, 'Early exit').
    held_strain = np.max(strains, axis=0)
    # A yielding object's damage is read at the end: its held strain decides nothing.
    yields = spec.yield_strain is not None
    if yields and not hasattr(backend, "permanent_strain"):
        raise ValueError(f"{type(backend).__name__} has no plastic springs: an object with a"
                         " yield_strain needs backend='particles'")
    strain_limit = math.inf if yields else spec.strain_limit
    decided = held_strain > strain_limit
    at = _Last(np.full(b, len(strains)), np.zeros(b), np.zeros(b), np.full(b, before.time_s))
    lost = np.zeros(b, dtype=bool)
    drop_trail = (1.0 - cfg.drop_fraction) * cfg.lift_height_m + cfg.slip_tolerance_m
    end, trail = before, np.zeros(b)
    if not (early_exit and decided.all()):
        heavier = cfg.lift_weight_scale != 1.0
        if heavier:
            backend.set_inertial_load(0.0, cfg.lift_weight_scale)
        try:
            backend.lift_to(before.lift_z_m + cfg.lift_height_m, cfg.lift_duration_s)
            phases = [cfg.lift_duration_s] * cfg.samples + [cfg.hold_s] * (
                cfg.samples if cfg.hold_s > 0 else 0)
            for duration in phases:
                end = reading(duration)
                trail = (end.lift_z_m - before.lift_z_m) - (end.lowest_z_m - before.lowest_z_m)
                open_ = ~decided
                # Held until the object first trails by more than the tolerance (then lost).
                lost |= open_ & (trail > cfg.slip_tolerance_m)
                held_strain = np.where(open_ & ~lost, np.maximum(held_strain, strains[-1]),
                                       held_strain)
                at.record(open_, len(strains), end.lowest_z_m - before.lowest_z_m, trail,
                          end.time_s)
                decided |= (held_strain > strain_limit) | (trail > drop_trail)
                if early_exit and decided.all():
                    break
        finally:
            if heavier:
                backend.set_inertial_load(0.0, 1.0)
    strain = np.array(strains)  # (R, B), one row per reading, squeezed then lifted
    rows = np.arange(len(strains))[:, None] < at.readings[None, :]
    max_strain = np.max(np.where(rows, strain, -np.inf), axis=0)
    risen, trail = at.risen, at.trail
    residual = None
    if release and released_after_hold(spec, cfg):
        residual = _release_and_settle(backend, rest, before, rest_pts, cfg)
    wall = time.perf_counter() - wall0
    damage = backend.permanent_strain() if yields else None
    judged = held_strain if not yields else damage if residual is None else residual
    crushed = judged > spec.strain_limit
    outcomes = []
    for i in range(b):
        if crushed[i]:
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
                max_strain=float(max_strain[i]),
                wall_time_s=wall / b,
                sim_time_s=float(at.time_s[i] - rest.time_s),
                held_strain=float(held_strain[i]),
                permanent_strain=None if damage is None else float(damage[i]),
                residual_strain=None if residual is None else float(residual[i]),
            )
        )
    return outcomes


def released_after_hold(spec: ObjectSpec, cfg: TrialSettings) -> bool:
    """Whether a trial of ``spec`` under ``cfg`` releases it after the hold and judges the
    strain it keeps (the module docstring)."""
    return spec.yield_strain is not None and cfg.release_settle_s > 0


def _release_and_settle(backend: GraspBackend, rest: Sensors, before: Sensors,
                        rest_pts: np.ndarray, cfg: TrialSettings) -> np.ndarray:
    """Lower the object to where the lift began, open the palms to their start gap and let
    it settle; return (B,) the squeeze strain it keeps (a dropped copy is lowered onto the
    ground too: the palms move, it does not)."""
    backend.lift_to(before.lift_z_m, cfg.lift_duration_s)
    lowered = backend.advance(cfg.lift_duration_s)
    backend.squeeze_gap(rest.palm_gap_m, cfg.approach_rate_m_s)
    backend.advance(max(float(np.max(rest.palm_gap_m - lowered.palm_gap_m)), 0.0)
                    / cfg.approach_rate_m_s)
    # The released object rings (its own damping is light) and may roll: the strain of its
    # mean shape in its own frame over the settle's second half is its settled one; the
    # extent of a ringing shape, and so a mean of strains, reads wider than it rests.
    backend.advance(cfg.release_settle_s / 2.0)
    shapes = []
    for _ in range(2 * cfg.samples):
        backend.advance(cfg.release_settle_s / (4.0 * cfg.samples))
        shapes.append(body_frame(rest_pts, backend.positions_m()))
    return squeeze_strain(rest_pts, np.mean(shapes, axis=0))
