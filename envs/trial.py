"""One grasp trial on the two-palm rig: squeeze, lift by h, hold, and say what happened.

Outcomes, judged in this order:

| outcome | when |
|---|---|
| ``diverged`` | the simulation blew up (``SimulationDiverged``); the message is in ``error`` |
| ``crushed`` | the squeeze strain exceeded ``spec.strain_limit`` while the object was held |
| ``dropped`` | the object rose less than ``drop_fraction``·h |
| ``slipped`` | it rose, but trails the palms by more than ``slip_tolerance_m`` |
| ``success`` | it rose with the palms and was held |

The squeeze strain is :func:`squeeze_strain`, in the object's own frame (a rolling object
is not a squeezed one). "Held": every reading before the lift, and each lift or hold
reading until the object first trails the palms by more than ``slip_tolerance_m``. A grasp
that loses the object lets force-mode palms close on what is left between them: that
strain comes after the loss and makes the outcome ``dropped`` or ``slipped``, never ``crushed``.

Written against ``GraspBackend`` only. Also home of the rig motions that the probes share
(``sample``, ``close_gap``, ``close_to_touch``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from envs.lattice import Lattice
from envs.objects import ObjectSpec
from envs.physics.base import GraspBackend, Sensors, SimulationDiverged, lift_peak_accel_m_s2
from envs.validation import FRACTION, NON_NEGATIVE, POSITIVE, Bounds, validate_fields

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

    def __post_init__(self) -> None:
        validate_fields(self, {
            "squeeze_ramp_s": NON_NEGATIVE, "squeeze_settle_s": POSITIVE,
            "approach_rate_m_s": POSITIVE, "lift_height_m": POSITIVE,
            "lift_duration_s": POSITIVE, "hold_s": NON_NEGATIVE, "slip_tolerance_m": POSITIVE,
            "drop_fraction": FRACTION, "samples": Bounds(1, 1000, integer=True),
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
    """How far the object's lowest point rose."""
    max_strain: float
    """Largest squeeze strain of the object at any reading (:func:`squeeze_strain`)."""
    wall_time_s: float
    sim_time_s: float
    held_strain: float = math.nan
    """Largest squeeze strain while the object was held (what ``crushed`` judges)."""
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
    p = points_m - points_m.mean(axis=1, keepdims=True)
    u, _, vt = np.linalg.svd(np.einsum("bni,bnj->bij", a, p))
    # R maps rest to present (p ≈ R a); a reflection is no rotation: flip the last axis.
    flip = np.sign(np.linalg.det(np.einsum("bij,bjk->bik", u, vt)))
    vt[:, 2, :] *= flip[:, None]
    rot = np.einsum("bji,bkj->bik", vt, u)  # V diag(1, 1, flip) U^T
    body = np.einsum("bni,bij->bnj", p, rot)  # p @ R: the present shape in the rest frame
    return 1.0 - np.ptp(body[:, :, 0], axis=1) / np.ptp(a[:, :, 0], axis=1)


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
) -> list[GraspOutcome]:
    """Squeeze with ``command`` (N, or m of palm travel), lift by h, hold; judge the outcome.

    Returns one outcome per batch copy (``command`` may give one value per copy), judged as
    the module docstring's table says. A divergence ends the pass: every copy of it is
    ``diverged`` (a batched caller retries a copy alone to tell which one blew up).
    """
    if control_mode not in CONTROL_MODES:
        raise ValueError(f"control_mode={control_mode!r} is unknown; allowed: {CONTROL_MODES}")
    cfg = settings or TrialSettings()
    b = backend.batch_size
    cmd = np.broadcast_to(np.asarray(command, dtype=float), (b,)).copy()
    if not np.all(np.isfinite(cmd)) or np.any(cmd < 0):
        raise ValueError(f"command={command!r} must be finite and >= 0")
    wall0 = time.perf_counter()
    try:
        return _squeeze_lift_hold(backend, spec, cmd, control_mode, cfg, lattice, wall0)
    except SimulationDiverged as exc:
        wall = (time.perf_counter() - wall0) / b
        return [GraspOutcome("diverged", float(c), control_mode, math.nan, math.nan, 0.0,
                             math.nan, wall, exc.time_s, math.nan, str(exc)) for c in cmd]


def _squeeze_lift_hold(backend: GraspBackend, spec: ObjectSpec, cmd: np.ndarray,
                       control_mode: str, cfg: TrialSettings, lattice: Lattice | None,
                       wall0: float) -> list[GraspOutcome]:
    b = backend.batch_size
    rest = backend.reset(spec, lattice)
    rest_pts = backend.positions_m()
    width0 = x_extent(rest)
    strains: list[np.ndarray] = []

    def readings(duration_s: float) -> list[Sensors]:
        out = []
        for _ in range(cfg.samples):
            out.append(backend.advance(duration_s / cfg.samples))
            strains.append(squeeze_strain(rest_pts, backend.positions_m()))
        return out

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
    backend.lift_to(before.lift_z_m + cfg.lift_height_m, cfg.lift_duration_s)
    lifted = readings(cfg.lift_duration_s)
    if cfg.hold_s > 0:
        lifted += readings(cfg.hold_s)
    squeezed += settle
    end = lifted[-1]
    strain = np.array(strains)  # (R, B), one row per reading, squeezed then lifted
    trails = np.array([(s.lift_z_m - before.lift_z_m) - (s.lowest_z_m - before.lowest_z_m)
                       for s in lifted])
    # Held until the object first trails by more than the tolerance (then it stays lost).
    lost = np.cumsum(trails > cfg.slip_tolerance_m, axis=0) > 0
    held = np.vstack([np.ones((len(squeezed), b), dtype=bool), ~lost])
    held_strain = np.max(np.where(held, strain, -np.inf), axis=0)
    risen = end.lowest_z_m - before.lowest_z_m
    trail = trails[-1]
    wall = time.perf_counter() - wall0
    outcomes = []
    for i in range(b):
        if held_strain[i] > spec.strain_limit:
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
                max_strain=float(strain[:, i].max()),
                wall_time_s=wall / b,
                sim_time_s=float(end.time_s - rest.time_s),
                held_strain=float(held_strain[i]),
            )
        )
    return outcomes
