# ruff: noqa: E501 - the docstring tables keep one row per line, as Gymnasium writes them
"""The phases and disturbances of one SoftGrasp/GripForce-v0 episode, drawn from a seed.

An episode runs at a fixed control rate through four phases: squeeze (the object on the
ground), lift (minimum jerk to h), carry and hold. The carry holds three disturbances and the
hold one, each drawn per episode from the env's ``np_random``:

| disturbance | how it is imposed | magnitude |
|---|---|---|
| vertical carry move | the lift goes up (or down) by dz and back, two minimum-jerk segments of ``vertical_move_s`` each; dz gives the drawn peak acceleration, 10 dz / (sqrt(3) T^2) | ``vertical_accel_m_s2`` |
| lateral carry swing | an inertial load a sin(2 pi t / ``lateral_period_s``) along y, tangential to both palms (``set_inertial_load``): one full period, so the rig ends at rest | ``lateral_accel_m_s2`` |
| jerk | one short minimum-jerk lift segment of ``jerk_s``, up or down | ``jerk_accel_m_s2`` |
| load poured in | gravity on the object scaled from 1 to 1 + f over ``pour_s`` (weight only: the poured mass adds no inertia) | ``added_load_fraction`` f |

Each magnitude is drawn uniformly from its (low, high) range, its sign (vertical, lateral,
jerk) with probability 1/2. :func:`quasi_static_min_force_n` gives the least squeeze
force that holds the load at each step, load(t) / (2 mu), with load(t) = m |g_eff(t) - a(t)|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from softgrasp.envs.physics.base import GRAVITY_M_S2
from softgrasp.envs.util.validation import POSITIVE, Bounds, check_range, validate_fields

PHASES = ("squeeze", "lift", "carry", "hold")
_ACCEL_RANGE = Bounds(0.0, 50.0)
_LOAD_RANGE = Bounds(0.0, 5.0)
# Minimum-jerk peak acceleration of a rise dz in T: 10 dz / (sqrt(3) T^2).
_PEAK_ACCEL_PER_RISE = 10.0 / math.sqrt(3.0)


def _check_pair(name: str, pair: tuple[float, float], bounds: Bounds) -> None:
    if len(pair) != 2:
        raise ValueError(f"{name}={pair!r} must be a (low, high) pair")
    for i, v in enumerate(pair):
        check_range(f"{name}[{i}]", v, bounds)
    if pair[0] > pair[1]:
        raise ValueError(f"{name}={pair!r}: low must not exceed high")


@dataclass(frozen=True)
class GripSchedule:
    """The phases' durations and the disturbances' ranges (see the module docstring)."""

    control_hz: float = 50.0
    squeeze_s: float = 0.2
    lift_s: float = 0.4
    carry_s: float = 0.8
    hold_s: float = 0.6
    vertical_move_s: float = 0.2
    lateral_period_s: float = 0.4
    jerk_s: float = 0.06
    pour_s: float = 0.1
    vertical_accel_m_s2: tuple[float, float] = (1.0, 4.0)
    lateral_accel_m_s2: tuple[float, float] = (1.0, 4.0)
    jerk_accel_m_s2: tuple[float, float] = (4.0, 10.0)
    added_load_fraction: tuple[float, float] = (0.2, 0.6)

    def __post_init__(self) -> None:
        validate_fields(self, {"control_hz": Bounds(1.0, 1000.0), "squeeze_s": POSITIVE,
                               "lift_s": POSITIVE, "carry_s": POSITIVE, "hold_s": POSITIVE,
                               "vertical_move_s": POSITIVE, "lateral_period_s": POSITIVE,
                               "jerk_s": POSITIVE, "pour_s": POSITIVE})
        for name in ("vertical_accel_m_s2", "lateral_accel_m_s2", "jerk_accel_m_s2"):
            _check_pair(name, getattr(self, name), _ACCEL_RANGE)
        _check_pair("added_load_fraction", self.added_load_fraction, _LOAD_RANGE)
        vertical = self.steps(2.0 * self.vertical_move_s) + self.steps(self.jerk_s)
        if vertical > self.carry_steps or self.steps(self.lateral_period_s) > self.carry_steps:
            raise ValueError(f"carry_s={self.carry_s!r} is too short for the carry moves"
                             f" ({2 * self.vertical_move_s + self.jerk_s:g} s) and the"
                             f" lateral swing ({self.lateral_period_s:g} s)")
        if self.steps(self.pour_s) > self.hold_steps:
            raise ValueError(f"hold_s={self.hold_s!r} is shorter than pour_s={self.pour_s!r}")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.control_hz

    def steps(self, duration_s: float) -> int:
        """Whole control steps that cover ``duration_s`` (at least 1)."""
        return max(1, int(math.ceil(duration_s * self.control_hz - 1e-9)))

    @property
    def squeeze_steps(self) -> int:
        return self.steps(self.squeeze_s)

    @property
    def lift_steps(self) -> int:
        return self.steps(self.lift_s)

    @property
    def carry_steps(self) -> int:
        return self.steps(self.carry_s)

    @property
    def hold_steps(self) -> int:
        return self.steps(self.hold_s)

    @cached_property
    def phase_starts(self) -> tuple[int, int, int, int]:
        s, li, c = self.squeeze_steps, self.lift_steps, self.carry_steps
        return (0, s, s + li, s + li + c)

    @cached_property
    def total_steps(self) -> int:
        return self.phase_starts[3] + self.hold_steps

    def phase_of(self, step: int) -> int:
        """Index into ``PHASES`` of control step ``step``."""
        starts = self.phase_starts
        return 3 if step >= starts[3] else 2 if step >= starts[2] else 1 if step >= starts[1] else 0


@dataclass(frozen=True)
class LiftSegment:
    """A minimum-jerk lift move: from the lift's height at ``step`` by ``rise_m`` in
    ``duration_s``."""

    step: int
    rise_m: float
    duration_s: float


@dataclass(frozen=True)
class EpisodePlan:
    """One episode's disturbances, drawn by :func:`draw_plan`."""

    vertical_accel_m_s2: float
    lateral_accel_m_s2: float
    jerk_accel_m_s2: float
    added_load_fraction: float
    segments: tuple[LiftSegment, ...]
    lateral_m_s2: np.ndarray = field(repr=False)
    """(T,) lateral inertial acceleration of each control step (its midpoint value)."""
    gravity_scale: np.ndarray = field(repr=False)
    """(T,) gravity scale of each control step."""

    def to_dict(self) -> dict[str, float]:
        return {"vertical_accel_m_s2": self.vertical_accel_m_s2,
                "lateral_accel_m_s2": self.lateral_accel_m_s2,
                "jerk_accel_m_s2": self.jerk_accel_m_s2,
                "added_load_fraction": self.added_load_fraction}


def _signed(rng: np.random.Generator, pair: tuple[float, float]) -> float:
    magnitude = float(rng.uniform(*pair))
    return magnitude if rng.random() < 0.5 else -magnitude


def _rise_for(peak_accel_m_s2: float, duration_s: float) -> float:
    return peak_accel_m_s2 * duration_s**2 / _PEAK_ACCEL_PER_RISE


def draw_plan(schedule: GripSchedule, lift_height_m: float,
              rng: np.random.Generator) -> EpisodePlan:
    """Draw one episode's disturbances (module docstring) from ``rng``."""
    sc = schedule
    _, lift0, carry0, hold0 = sc.phase_starts
    a_v = _signed(rng, sc.vertical_accel_m_s2)
    a_l = _signed(rng, sc.lateral_accel_m_s2)
    a_j = _signed(rng, sc.jerk_accel_m_s2)
    load = float(rng.uniform(*sc.added_load_fraction))
    move = sc.steps(sc.vertical_move_s)
    jerk = sc.steps(sc.jerk_s)
    slack = sc.carry_steps - 2 * move - jerk
    v0 = carry0 + int(rng.integers(0, slack + 1))
    j0 = v0 + 2 * move + int(rng.integers(0, carry0 + sc.carry_steps - jerk - v0 - 2 * move + 1))
    dz = _rise_for(a_v, sc.vertical_move_s)
    segments = (LiftSegment(lift0, lift_height_m, sc.lift_s),
                LiftSegment(v0, dz, sc.vertical_move_s),
                LiftSegment(v0 + move, -dz, sc.vertical_move_s),
                LiftSegment(j0, _rise_for(a_j, sc.jerk_s), sc.jerk_s))
    t = (np.arange(sc.total_steps) + 0.5) * sc.dt_s
    period = sc.steps(sc.lateral_period_s)
    l0 = carry0 + int(rng.integers(0, sc.carry_steps - period + 1))
    t_l = l0 * sc.dt_s
    inside = (t >= t_l) & (t < t_l + sc.lateral_period_s)
    lateral = np.where(inside, a_l * np.sin(2.0 * math.pi * (t - t_l) / sc.lateral_period_s), 0.0)
    pour = sc.steps(sc.pour_s)
    p0 = hold0 + int(rng.integers(0, sc.hold_steps - pour + 1))
    ramp = np.clip((np.arange(sc.total_steps) + 1 - p0) / pour, 0.0, 1.0)
    return EpisodePlan(a_v, a_l, a_j, load, segments, lateral, 1.0 + load * ramp)


def lift_accel_m_s2(plan: EpisodePlan, schedule: GripSchedule) -> np.ndarray:
    """(T,) the lift's vertical acceleration at each control step's midpoint, m/s²: the
    second derivative of each minimum-jerk segment, dz / T^2 (60 s - 180 s^2 + 120 s^3)."""
    t = (np.arange(schedule.total_steps) + 0.5) * schedule.dt_s
    acc = np.zeros_like(t)
    for seg in plan.segments:
        s = (t - seg.step * schedule.dt_s) / seg.duration_s
        inside = (s >= 0.0) & (s <= 1.0)
        acc += np.where(inside, seg.rise_m / seg.duration_s**2
                        * (60.0 * s - 180.0 * s**2 + 120.0 * s**3), 0.0)
    return acc


def load_n(plan: EpisodePlan, schedule: GripSchedule, mass_kg: float) -> np.ndarray:
    """(T,) the tangential load the palms must carry at each step once lifted, N:
    m |(0, a_lateral, g s + a_lift)| (in the rig's frame the object feels g s + a_lift
    downward and the lateral inertial load sideways)."""
    vertical = GRAVITY_M_S2 * plan.gravity_scale + lift_accel_m_s2(plan, schedule)
    return mass_kg * np.hypot(vertical, plan.lateral_m_s2)


def quasi_static_min_force_n(plan: EpisodePlan, schedule: GripSchedule, mass_kg: float,
                             friction: float) -> np.ndarray:
    """(T,) load(t) / (2 mu): the least squeeze force of two Coulomb palms (analysis only)."""
    return load_n(plan, schedule, mass_kg) / (2.0 * friction)
