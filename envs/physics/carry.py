"""What both backends share for carrying (``base.CarryBackend``): the ranges of
``set_inertial_load`` and the two shear readings, kept here so the backends stay short.

| backend | ``palm_shear_n`` |
|---|---|
| particles | :func:`stick_spring_shear_n`: the summed stick-spring forces -k_t e of each palm's contacts in the last step (the elastic part, on the friction cone while slipping; the contact damping is left out, as a strain-gauge shear sensor would low-pass it) |
| Bullet | :func:`quasi_static_shear_n`: Bullet reports no friction force for soft contacts (their lateralFriction fields read 0), so the load the palms carry, m (g_eff, a_lateral) less what the ground carries, is shared in proportion to the palms' normal forces; the object's own acceleration is left out |
"""

# ruff: noqa: E501 - the docstring table keeps one row per line

from __future__ import annotations

import math

import numpy as np

from softgrasp.envs.physics.base import GRAVITY_M_S2
from softgrasp.envs.util.validation import Bounds, check_range

INERTIAL_LOAD_BOUNDS = {"lateral_accel_m_s2": Bounds(-100.0, 100.0),
                        "gravity_scale": Bounds(0.0, 10.0)}
"""Allowed ranges of ``set_inertial_load``'s arguments."""


def check_inertial_load(lateral_accel_m_s2: float, gravity_scale: float) -> tuple[float, float]:
    """The two arguments as floats, or ``ValueError`` naming the one out of range."""
    check_range("lateral_accel_m_s2", lateral_accel_m_s2,
                INERTIAL_LOAD_BOUNDS["lateral_accel_m_s2"])
    check_range("gravity_scale", gravity_scale, INERTIAL_LOAD_BOUNDS["gravity_scale"])
    return float(lateral_accel_m_s2), float(gravity_scale)


def stick_spring_shear_n(pos: np.ndarray, vel: np.ndarray, dt_s: float, lift_z: np.ndarray,
                         p_anchor: np.ndarray, p_on: np.ndarray, kt: float) -> np.ndarray:
    """(B, 2) shear of the particle kernel's palm contacts from its (3, N, B) state.

    The kernel measured each offset e before integrating: x - v dt recovers those
    positions (exactly for the symplectic integrator; the explicit one is off by the last
    step's velocity change).
    """
    before = pos - vel * dt_s
    zrel = before[2] - lift_z[None, :]
    out = np.zeros((pos.shape[2], 2))
    for p in range(2):
        on = p_on[p] == 1
        ey = np.where(on, before[1] - p_anchor[p, 0], 0.0).sum(axis=0)
        ez = np.where(on, zrel - p_anchor[p, 1], 0.0).sum(axis=0)
        out[:, p] = kt * np.hypot(ey, ez)
    return out


def quasi_static_shear_n(mass_kg: float, lateral_accel_m_s2: float, gravity_scale: float,
                         ground_force_n: float, palm_force_n: np.ndarray) -> np.ndarray:
    """(2,) the quasi-static estimate of Bullet's shear per palm, N (module docstring)."""
    vertical = max(mass_kg * GRAVITY_M_S2 * gravity_scale - ground_force_n, 0.0)
    load = math.hypot(vertical, mass_kg * lateral_accel_m_s2)
    f = np.asarray(palm_force_n, dtype=float)
    share = f / f.sum() if f.sum() > 0 else np.zeros(2)
    return load * share
