"""What every physics backend offers the procedures: a two-palm squeeze-and-lift rig.

The procedures are written against :class:`GraspBackend` only, so PyBullet's soft body
(``bullet.py``) and the paper's own particle system (``particles.py``) run them unchanged.
A backend simulates ``batch_size`` independent copies of one object (PyBullet: always 1,
``supports_batching`` says which); every command takes a scalar or one value per copy,
every sensor returns one row per copy.

Frame: palms squeeze along x (palm 0 on the -x side, palm 1 on +x), the lift raises along z,
the object rests on the ground at z = 0, centred on x = y = 0, as ``Lattice`` places it.

Besides the protocol, this module holds what both backends compute the same way: the
timestep choice and its refusal (:func:`choose_dt_s`), the step count of a duration
(:func:`step_count`), the lift's minimum-jerk profile and its velocity, the force filter's
coefficient (:func:`filter_coefficient`), and the settings both backends share
(:data:`SHARED_SETTING_BOUNDS`, :class:`DivergenceLimits`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from softgrasp.envs.model.lattice import Lattice
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.util.validation import Bounds, validate_fields

GRAVITY_M_S2 = 9.81
# Steps of a duration are ceil(duration / dt - STEP_ROUNDING): a duration of whole steps
# is not rounded up by one more step because of floating-point noise in the division.
STEP_ROUNDING = 1e-9

SHARED_SETTING_BOUNDS: dict[str, Bounds] = {
    "force_filter_tau_s": Bounds(0.0, 1.0),
    "settle_s": Bounds(0.0, 10.0),
    "max_node_speed_m_s": Bounds(0.0, 1e6, low_inclusive=False),
    "max_bbox_growth": Bounds(1.0, 1e3, low_inclusive=False),
}
"""Allowed ranges of the settings every backend's settings class carries, by the same name:
``force_filter_tau_s`` (time constant of the sensed-force filter, s; 0 reads raw),
``settle_s`` (simulated settling at reset, s) and the :class:`DivergenceLimits` fields."""


class SimulationDiverged(RuntimeError):
    """The simulation blew up; the message says when (simulated s) and what was seen."""

    def __init__(self, time_s: float, cause: str) -> None:
        super().__init__(f"simulation diverged at t={time_s:.4f} s: {cause}")
        self.time_s = time_s
        self.cause = cause


@dataclass(frozen=True)
class DivergenceLimits:
    """When a backend declares a blow-up (:class:`SimulationDiverged`)."""

    max_node_speed_m_s: float
    """A node (particle) faster than this, m/s."""
    max_bbox_growth: float
    """A bounding-box extent above this multiple of its start."""

    def __post_init__(self) -> None:
        validate_fields(self, {name: SHARED_SETTING_BOUNDS[name]
                               for name in ("max_node_speed_m_s", "max_bbox_growth")})


@dataclass(frozen=True)
class Sensors:
    """What the rig reads, one row per batch copy, SI units.

    Attributes:
        time_s: simulated time since reset.
        palm_force_n: (B, 2) filtered normal force each palm presses on the object (>= 0).
        palm_x_m: (B, 2) x of each palm's effective contact face (palm 0 at -x, palm 1 at
            +x): where the object's outermost nodes sit when that palm just touches them. A
            backend whose contact keeps a collision margin reports the face moved inward by
            that margin, so the gap at first touch equals the object's x-extent.
        lift_z_m: (B,) height of the lift above its start (both palms ride on it).
        lowest_z_m: (B,) the object's lowest point above the ground.
        centroid_m: (B, 3) mean particle position.
        bbox_min_m, bbox_max_m: (B, 3) the object's axis-aligned bounding box.
        ground_force_n: (B,) normal force the ground carries: a scale reading of the weight
            while the object rests on it untouched.
    """

    time_s: float
    palm_force_n: np.ndarray
    palm_x_m: np.ndarray
    lift_z_m: np.ndarray
    lowest_z_m: np.ndarray
    centroid_m: np.ndarray
    bbox_min_m: np.ndarray
    bbox_max_m: np.ndarray
    ground_force_n: np.ndarray

    @property
    def palm_gap_m(self) -> np.ndarray:
        """(B,) distance between the two palm faces."""
        return self.palm_x_m[:, 1] - self.palm_x_m[:, 0]

    @property
    def squeeze_force_n(self) -> np.ndarray:
        """(B,) the mean of the two palms' forces."""
        return self.palm_force_n.mean(axis=1)


@runtime_checkable
class GraspBackend(Protocol):
    """The rig as the procedures drive it. Methods raise ``SimulationDiverged`` on blow-up.

    A backend class is built as ``Backend(batch_size=B, **settings)``; one that cannot
    batch (``supports_batching`` False) refuses any ``batch_size`` but 1.
    """

    supports_batching: ClassVar[bool]
    """Whether the class simulates more than one copy at once."""

    @property
    def batch_size(self) -> int: ...

    @property
    def dt_s(self) -> float: ...

    @property
    def time_s(self) -> float: ...

    def reset(self, spec: ObjectSpec, lattice: Lattice | None = None) -> Sensors:
        """Build the world: object at rest on the ground, palms open clear of it, lift at 0.

        The lattice defaults to ``discretize(spec)``; returns the settled sensor reading.
        """
        ...

    def open_palms(self, gap_m: float | np.ndarray) -> None:
        """Put the palms at ``gap_m`` apart, symmetric about x = 0, out of force mode."""
        ...

    def squeeze_force(self, force_n: float | np.ndarray, ramp_s: float) -> None:
        """Force mode: each palm pushes inward with ``force_n``, ramped in over ``ramp_s``."""
        ...

    def squeeze_gap(self, gap_m: float | np.ndarray, rate_m_s: float) -> None:
        """Displacement mode: move the palms, symmetric about x = 0, to ``gap_m`` apart at
        ``rate_m_s`` (closing speed of the gap), then hold them there stiffly."""
        ...

    def lift_to(self, height_m: float | np.ndarray, duration_s: float) -> None:
        """Raise the lift from where it is to ``height_m`` along :func:`lift_profile`."""
        ...

    def advance(self, duration_s: float) -> Sensors:
        """Simulate ``duration_s`` (rounded up to whole steps); return the sensors after it."""
        ...

    def sensors(self) -> Sensors: ...

    def positions_m(self) -> np.ndarray:
        """(B, N, 3) node (particle) positions in lattice order, m (a copy)."""
        ...

    def render_rgb(self, width: int = 320, height: int = 240, view=None) -> np.ndarray:
        """A (height, width, 3) uint8 picture of copy 0: ground, palms and the object
        coloured by strain, in ``view`` (an ``softgrasp.envs.physics.render.SceneView``; default:
        around the
        object's rest shape)."""
        ...

    def cache_key(self) -> str:
        """Everything besides the object that changes results (backend, timestep rule,
        settings, library versions): result caches key on it with the object's spec."""
        ...

    def close(self) -> None: ...


@runtime_checkable
class CarryBackend(GraspBackend, Protocol):
    """A rig that also carries: what SoftGrasp/GripForce-v0 needs besides the grasp."""

    def set_inertial_load(self, lateral_accel_m_s2: float = 0.0,
                          gravity_scale: float = 1.0) -> None:
        """From now on the object feels gravity times ``gravity_scale`` (a load poured in)
        and, in the rig's frame, the inertial force of the rig accelerating at
        ``lateral_accel_m_s2`` along +y (along both palm faces). ``reset`` restores (0, 1)."""
        ...

    def palm_shear_n(self) -> np.ndarray:
        """(B, 2) magnitude of the tangential (y, z) force at each palm, N."""
        ...


def choose_dt_s(
    requested_dt_s: float | None, stable_dt_s: float, default_dt_s: float, detail: str = ""
) -> float:
    """The step a backend runs one object at: ``default_dt_s`` when none was requested,
    else the requested step, which must not exceed ``stable_dt_s``.

    Raises ``ValueError`` naming the requested step and the stable bound; ``detail`` (the
    backend's own explanation of the bound) goes in parentheses after the bound.
    """
    if requested_dt_s is None:
        return float(default_dt_s)
    if requested_dt_s > stable_dt_s:
        why = f" ({detail})" if detail else ""
        raise ValueError(
            f"dt_s={requested_dt_s:g} exceeds the stable bound {stable_dt_s:.6g} s{why};"
            " use a smaller dt_s or None"
        )
    return float(requested_dt_s)


def step_count(duration_s: float, dt_s: float) -> int:
    """Whole steps that cover ``duration_s``: ceil(duration / dt - ``STEP_ROUNDING``)."""
    return int(math.ceil(duration_s / dt_s - STEP_ROUNDING))


def filter_coefficient(dt_s: float, tau_s: float) -> float:
    """Per-step gain a of the first-order filter y += a (x - y) with time constant
    ``tau_s``: min(1, dt / tau), and 1 (the raw reading) for tau = 0."""
    return 1.0 if tau_s == 0.0 else min(1.0, dt_s / tau_s)


def lift_profile(t_s: np.ndarray | float, height_m: float, duration_s: float) -> np.ndarray:
    """Minimum-jerk lift from 0 to ``height_m`` in ``duration_s``: zero speed and
    acceleration at both ends, so the only inertial load is the profile's own."""
    s = np.clip(np.asarray(t_s, dtype=float) / duration_s, 0.0, 1.0)
    return height_m * (10 * s**3 - 15 * s**4 + 6 * s**5)


def lift_velocity_at_phase(s: float, height_m: float, duration_s: float) -> float:
    """Velocity of :func:`lift_profile` at phase s = t / duration in [0, 1]:
    h / T * 30 s^2 (1 - s)^2.

    Plain arithmetic, so it takes floats or arrays and numba compiles it as it is: the
    particle kernel inlines this very function.
    """
    return height_m / duration_s * 30.0 * s * s * (1.0 - s) * (1.0 - s)


def lift_velocity(t_s: np.ndarray | float, height_m: float, duration_s: float) -> np.ndarray:
    """d/dt of :func:`lift_profile`, m/s (zero before the start and after the end)."""
    s = np.clip(np.asarray(t_s, dtype=float) / duration_s, 0.0, 1.0)
    return lift_velocity_at_phase(s, height_m, duration_s)


def lift_peak_accel_m_s2(height_m: float, duration_s: float) -> float:
    """Peak |acceleration| of :func:`lift_profile`: 10 h / (sqrt(3) T^2)."""
    return 10.0 * abs(height_m) / (math.sqrt(3.0) * duration_s**2)


def as_batch(value: float | np.ndarray, batch_size: int, name: str) -> np.ndarray:
    """Broadcast a command to one float per copy, refusing NaN and wrong lengths."""
    arr = np.broadcast_to(np.asarray(value, dtype=float), (batch_size,)).copy()
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}={value!r} must be finite")
    return arr
