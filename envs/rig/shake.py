"""Shake robustness and damage after a grasp (DefGraspSim's shake test, vertical then
horizontal).

**Vertical.** After a trial's hold, the palms move up and down in minimum-jerk strokes of
rising peak acceleration a_1 < a_2 < ... (each stroke of duration T and height
d = a T² / (10/√3)): at the start of an up stroke and the end of a down stroke the object's
load is m (g + a). The acceleration *held* is the largest a of a full cycle after which the
object still followed the palms within the trial's slip tolerance; 0 when it was not held to
begin with.

**Horizontal.** The same grasp is made again (the backends are deterministic, so it is the
same grasp) and shaken along the palm faces (y) on the same ladder: one sine period
a sin(π t / T) of duration 2T per level, then T at rest. Neither backend's palms move along
y, so the shake is imposed in the rig's frame as the inertial force -m a(t) on the object
(``CarryBackend.set_inertial_load``, the carry of SoftGrasp/GripForce-v0), piecewise
constant over ``lateral_chunk_s``. Friction must then carry m·sqrt(g² + a²). A level is held
when, after its rest, the object has moved along y by no more than the slip tolerance (a
permanent slide, not the elastic sway) and still follows the palms vertically.

Both show what a margin over F* buys. A backend without ``set_inertial_load`` gets no
horizontal test (NaN).

**A ladder that diverges.** A ``SimulationDiverged`` in a stroke ends that ladder, and its
result says so (``vertical_diverged``, ``lateral_diverged``, with the message in ``error``):
the acceleration held is then the level reached before the blow-up, not the level at which
the grip gave way, and the scoring keeps the two apart. In a batch the backend raises for
the whole pass, so every copy still held when it raised is flagged; a copy that had already
lost its grip keeps its result, which the divergence did not change.

The damage proxy of the same grasp: its peak squeeze strain while held (the trial's
``held_strain``) and the elastic energy stored in the lattice springs at the end of the hold,
sum of k (|x_i - x_j| - l_0)² / 2 (J).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.model.stiffness import spring_energy_j
from softgrasp.envs.physics.base import (
    CarryBackend,
    GraspBackend,
    SimulationDiverged,
    lift_peak_accel_m_s2,
)
from softgrasp.envs.rig.trial import (
    GraspOutcome,
    TrialSettings,
    grasp_trial,
    released_after_hold,
)
from softgrasp.envs.util.validation import POSITIVE, Bounds, check_bool, validate_fields


@dataclass(frozen=True)
class ShakeSettings:
    """The ladder of peak accelerations and the stroke that makes each."""

    start_accel_m_s2: float = 1.0
    growth: float = 1.25
    """Each cycle's peak acceleration is this times the last's."""
    max_accel_m_s2: float = 60.0
    """The ladder stops here (about 6 g): a grasp that holds it holds everything tested."""
    stroke_s: float = 0.1
    """Duration T of each up and each down stroke, and of each half sine sideways."""
    lateral: bool = True
    """Also shake horizontally (a second, identical grasp; where the backend carries)."""
    lateral_chunk_s: float = 0.01
    """The sideways acceleration is held constant over chunks of this length (T/10: the
    sine's peak is reached within 1.3%)."""

    def __post_init__(self) -> None:
        validate_fields(self, {"start_accel_m_s2": POSITIVE, "max_accel_m_s2": POSITIVE,
                               "growth": Bounds(1.0, 10.0, False, True), "stroke_s": POSITIVE,
                               "lateral_chunk_s": POSITIVE})
        check_bool("ShakeSettings.lateral", self.lateral)
        if self.lateral_chunk_s > self.stroke_s:
            raise ValueError(f"ShakeSettings.lateral_chunk_s={self.lateral_chunk_s!r} must be"
                             f" at most stroke_s={self.stroke_s!r}")

    def ladder_m_s2(self) -> np.ndarray:
        n = int(math.floor(math.log(self.max_accel_m_s2 / self.start_accel_m_s2)
                           / math.log(self.growth) + 1e-9)) + 1
        return self.start_accel_m_s2 * self.growth ** np.arange(max(n, 0))


@dataclass(frozen=True)
class ShakeResult:
    """One grasp's shake test and damage proxy."""

    accel_held_m_s2: float
    """Largest peak vertical acceleration held (0: not held after the hold, or the first
    cycle already lost it)."""
    strain_energy_j: float
    """Elastic energy in the lattice springs at the end of the hold, J (NaN: unknown)."""
    lateral_accel_held_m_s2: float = math.nan
    """Largest peak horizontal acceleration held (0: not held; NaN: not tested)."""
    vertical_diverged: bool = False
    """The vertical ladder ended in a divergence while this grasp still held:
    ``accel_held_m_s2`` is the level it reached, not the level it lost its grip at."""
    lateral_diverged: bool = False
    """The same for the horizontal ladder and ``lateral_accel_held_m_s2``."""
    error: str | None = None
    """The divergence message of the ladder that diverged (the vertical's if both did)."""

    @property
    def diverged(self) -> bool:
        """Either ladder diverged: the shake did not find where this grasp lets go."""
        return self.vertical_diverged or self.lateral_diverged


@dataclass
class _Ladder:
    """One ladder's outcome per copy: the level held, and which copies it left held when
    the simulation diverged (none when it ran to its end)."""

    best_m_s2: np.ndarray
    diverged: np.ndarray
    error: str | None = None

    def flag(self, redo: np.ndarray, error: str | None) -> None:
        """Mark the copies ``redo`` diverged too (a regrasp's divergence is no grip lost)."""
        self.diverged |= redo
        self.error = self.error or error


def _regrasp_diverged(held: np.ndarray, again: list[GraspOutcome]
                      ) -> tuple[np.ndarray, str | None]:
    """The held copies whose grasp made again diverged, and the first one's message."""
    redo = held & np.array([o.diverged for o in again])
    return redo, again[int(np.argmax(redo))].error if redo.any() else None


def _trail_m(backend: GraspBackend) -> np.ndarray:
    s = backend.sensors()
    return s.lift_z_m - s.lowest_z_m


def _mean_y_m(backend: GraspBackend) -> np.ndarray:
    return backend.positions_m()[:, :, 1].mean(axis=1)


def _vertical_ladder(backend: GraspBackend, held: np.ndarray, trial: TrialSettings,
                     cfg: ShakeSettings) -> _Ladder:
    out = _Ladder(np.zeros(backend.batch_size), np.zeros(backend.batch_size, dtype=bool))
    ref = _trail_m(backend)
    base_z = backend.sensors().lift_z_m
    try:
        for accel in cfg.ladder_m_s2():
            if not held.any():
                break
            height = accel * cfg.stroke_s**2 / lift_peak_accel_m_s2(1.0, 1.0)
            for target in (base_z + height, base_z):
                backend.lift_to(target, cfg.stroke_s)
                backend.advance(cfg.stroke_s)
                held &= _trail_m(backend) - ref <= trial.slip_tolerance_m
            out.best_m_s2 = np.where(held, accel, out.best_m_s2)
    except SimulationDiverged as exc:
        out.diverged, out.error = held.copy(), str(exc)
    return out


def _lateral_ladder(backend: CarryBackend, held: np.ndarray, trial: TrialSettings,
                    cfg: ShakeSettings) -> _Ladder:
    out = _Ladder(np.zeros(backend.batch_size), np.zeros(backend.batch_size, dtype=bool))
    ref, y0 = _trail_m(backend), _mean_y_m(backend)
    chunks = max(1, round(2.0 * cfg.stroke_s / cfg.lateral_chunk_s))
    phase = np.pi * (np.arange(chunks) + 0.5) / chunks  # chunk midpoints of one period
    try:
        for accel in cfg.ladder_m_s2():
            if not held.any():
                break
            for a in accel * np.sin(2.0 * phase):
                backend.set_inertial_load(float(a), 1.0)
                backend.advance(2.0 * cfg.stroke_s / chunks)
            backend.set_inertial_load(0.0, 1.0)
            backend.advance(cfg.stroke_s)
            held &= np.abs(_mean_y_m(backend) - y0) <= trial.slip_tolerance_m
            held &= _trail_m(backend) - ref <= trial.slip_tolerance_m
            out.best_m_s2 = np.where(held, accel, out.best_m_s2)
    except SimulationDiverged as exc:
        out.diverged, out.error = held.copy(), str(exc)
    finally:
        backend.set_inertial_load(0.0, 1.0)
    return out


def shake_after_trial(backend: GraspBackend, spec: ObjectSpec, command: float | np.ndarray,
                      control_mode: str = "force", trial: TrialSettings | None = None,
                      settings: ShakeSettings | None = None
                      ) -> tuple[list[GraspOutcome], list[ShakeResult]]:
    """A grasp trial per copy, then the vertical shake ladder on the copies it left held;
    then the same grasp again and the horizontal ladder (module docstring)."""
    trial = trial or TrialSettings()
    cfg = settings or ShakeSettings()
    lattice = discretize(spec)  # one lattice for both grasps and the strain energy
    outcomes = grasp_trial(backend, spec, command, control_mode, trial, lattice)
    b = backend.batch_size
    if all(o.diverged for o in outcomes):
        return outcomes, [ShakeResult(0.0, math.nan, 0.0)] * b
    held = np.array([o.success for o in outcomes])
    redo, redo_error = np.zeros(b, dtype=bool), None
    released = released_after_hold(spec, trial)
    if released:
        # The scored trial released the object to read its damage: the same grasp again,
        # held, is the one shaken. Its divergence is flagged as the lateral regrasp's is.
        again = grasp_trial(backend, spec, command, control_mode, trial, lattice,
                            release=False)
        redo, redo_error = _regrasp_diverged(held, again)
        held &= ~redo
    pts = backend.positions_m()
    energy = spring_energy_j(lattice, pts) if pts.shape[1] == len(lattice.points) else (
        np.full(b, math.nan))
    vertical = _vertical_ladder(backend, held.copy(), trial, cfg)
    vertical.flag(redo, redo_error)
    # NaN: no horizontal test; zeros: a grasp that did not hold holds no acceleration.
    lateral = _Ladder(np.full(b, math.nan), np.zeros(b, dtype=bool))
    if cfg.lateral and isinstance(backend, CarryBackend):
        lateral.best_m_s2 = np.zeros(b)
        if held.any():
            again = grasp_trial(backend, spec, command, control_mode, trial, lattice,
                                release=False)
            # Held again unless it diverged; an object that yields is judged by the released
            # trial's damage, which a grasp left held does not read.
            again_held = np.array([o.success or (released and not o.diverged) for o in again])
            lateral = _lateral_ladder(backend, held & again_held, trial, cfg)
            # The same grasp made again can itself diverge: that too is no grip lost.
            lateral.flag(*_regrasp_diverged(held, again))
    return outcomes, [
        ShakeResult(float(a), float(e), float(h), bool(dv), bool(dl),
                    vertical.error if dv else lateral.error if dl else None)
        for a, e, h, dv, dl in zip(vertical.best_m_s2, energy, lateral.best_m_s2,
                                   vertical.diverged, lateral.diverged, strict=True)]
