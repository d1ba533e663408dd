"""The particle kernel's arrays for one lattice and batch, at rest on the ground.

``ParticleBackend.reset`` builds them here: the particles at the static sag (or the rest
shape), the springs, the contact constants, the ground anchors the sag solve tied, the
palms, the lift, the force filters and the divergence limits, as the named tuples of
``particle_kernel``. What it builds is described with the model in ``particles.py``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from softgrasp.envs.model.generic.spring_laws import spring_law
from softgrasp.envs.model.lattice import Lattice
from softgrasp.envs.model.stiffness import bottom_contact_set
from softgrasp.envs.physics.base import filter_coefficient
from softgrasp.envs.physics.particles import kernel
from softgrasp.envs.physics.particles.settings import Derived, ParticleSettings


class KernelArrays(NamedTuple):
    groups: tuple
    """(state, springs, env, anchors, palms, lift, sensing, limits): ``run_steps``'s
    arguments but the clock; the palms' x and target are to be set (``open_palms``)."""
    extent_m: float
    """The largest extent of the rest shape (the bounding-box limit's unit)."""
    open_gap_m: float
    """The palms' open gap: the width plus ``open_clearance_fraction`` on each side."""


def allocate(lattice: Lattice, d: Derived, s: ParticleSettings, b: int, dt_s: float,
             gravity_m_s2: float) -> KernelArrays:
    """B copies of ``lattice`` at rest, with the derived constants ``d``."""
    n = lattice.num_particles
    rest_pos = lattice.points if d.sag is None else lattice.points + d.sag
    state = kernel.ParticleState(
        pos=np.ascontiguousarray(np.broadcast_to(rest_pos.T[:, :, None], (3, n, b))),
        vel=np.zeros((3, n, b)),
        frc=np.zeros((3, n, b)),
    )
    order = _spring_order(lattice.spring_mu_n_s_per_m)
    law = spring_law(lattice)
    springs = kernel.Springs(
        si=np.ascontiguousarray(lattice.springs[order, 0], dtype=np.int32),
        sj=np.ascontiguousarray(lattice.springs[order, 1], dtype=np.int32),
        rest=np.ascontiguousarray(lattice.rest_lengths[order], dtype=np.float64),
        k=np.ascontiguousarray(lattice.spring_k_n_per_m[order], dtype=np.float64),
        mu=np.ascontiguousarray(lattice.spring_mu_n_s_per_m[order], dtype=np.float64),
        tmp=np.zeros((3, b)),
        knee=_in_order(law.knee_m, order),
        k_extra=_in_order(law.extra_n_per_m, order),
        yield_len=_in_order(law.yield_m, order),
        plastic=np.zeros((len(law.yield_m), b)),
    )
    mu_ground = lattice.spec.friction if s.ground_friction is None else s.ground_friction
    env = kernel.Environment(
        masses=np.ascontiguousarray(lattice.masses_kg, dtype=np.float64),
        gravity=gravity_m_s2, kc=d.kc, cn=d.cn,
        kt=d.kt, ct=d.ct, mu_palm=float(lattice.spec.friction), mu_ground=float(mu_ground),
    )
    # The static sag was solved with the bottom layer tied to anchors at rest: lay them.
    anchors = kernel.Anchors(
        g_anchor=np.ascontiguousarray(
            np.broadcast_to(lattice.points[:, :2].T[:, :, None], (2, n, b))
        ),
        g_on=np.zeros((n, b), dtype=np.uint8),
        p_anchor=np.zeros((2, 2, n, b)),
        p_on=np.zeros((2, n, b), dtype=np.uint8),
    )
    if d.sag is not None:
        anchors.g_on[bottom_contact_set(lattice)] = 1
    width = float(np.ptp(lattice.points[:, 0]))
    extent = float(np.ptp(lattice.points, axis=0).max())
    m_obj = lattice.particle_mass_kg * n if lattice.particle_masses_kg is None else float(
        lattice.particle_masses_kg.sum())
    palm_mass = s.palm_mass_ratio * m_obj
    k_est = 2.0 * _mean_stiffness(lattice) * max(d.n_face, 1)
    palms = kernel.Palms(
        palm_x=np.empty((2, b)), palm_v=np.zeros((2, b)), mode=np.zeros(b, dtype=np.int8),
        target_x=np.empty((2, b)), palm_speed=np.zeros(b), f_from=np.zeros(b),
        f_to=np.zeros(b), f_t0=0.0, f_ramp=0.0, palm_mass=palm_mass,
        palm_c=2.0 * s.palm_damping_ratio * math.sqrt(palm_mass * k_est),
    )
    lift = kernel.Lift(lift_z0=np.zeros(b), lift_dz=np.zeros(b), lift_t0=0.0,
                       lift_dur=0.0, lift_z=np.zeros(b), lift_v=np.zeros(b))
    # Start the ground reading at the weight: the sag solve already carries it.
    weight = lattice.spec.mass_kg * gravity_m_s2 if d.sag is not None else 0.0
    sensing = kernel.Sensing(
        palm_f_raw=np.zeros((2, b)), palm_f_filt=np.zeros((2, b)),
        ground_f_raw=np.zeros(b), ground_f_filt=np.full(b, weight),
        filt_alpha=filter_coefficient(dt_s, s.force_filter_tau_s),
    )
    limits = kernel.Limits(vmax=s.divergence.max_node_speed_m_s,
                           bbox_limit=s.divergence.max_bbox_growth * extent, palm_limit=0.0)
    return KernelArrays((state, springs, env, anchors, palms, lift, sensing, limits), extent,
                        width * (1.0 + 2.0 * s.open_clearance_fraction))


def _spring_order(mu: np.ndarray) -> np.ndarray:
    """The springs' order in the kernel: the lattice's, except that a damped spring comes
    first when some are damped and the first is not (regions with and without damping):
    the kernel reads ``mu[0] == 0`` as every spring being undamped."""
    order = np.arange(len(mu))
    damped = np.flatnonzero(mu != 0.0)
    if len(damped) and mu[0] == 0.0:
        order = np.concatenate([damped[:1], np.delete(order, damped[0])])
    return order


def _in_order(values: np.ndarray, order: np.ndarray) -> np.ndarray:
    """A law's per-spring array in the kernel's spring order (empty stays empty: law off)."""
    return np.ascontiguousarray(values[order] if len(values) else values, dtype=np.float64)


def _mean_stiffness(lattice: Lattice) -> float:
    """The paper's k, or the springs' mean k: the palm damper's scale (a soft setting)."""
    if lattice.uniform_springs:
        return float(lattice.spring_stiffness_n_per_m)
    return float(np.mean(lattice.spring_k_n_per_m))
