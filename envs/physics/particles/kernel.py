"""The particle system's numba kernel: many whole steps of every batch copy in one call.

Layout: positions, velocities and forces are (3, N, B) float64 (component, particle,
batch), spring indices int32. The batch is innermost: one spring's index pair is read once
and the B copies are updated by a contiguous loop the compiler vectorizes; below
``SIMD_MIN_BATCH`` copies a scalar copy-major loop is faster and is used instead
(docs/measurements.md, 'Particle kernel speed'). One step computes gravity, the penalty
contacts with their stick-slip friction, the springs, integrates the particles and the
palms, filters the sensed forces and checks for divergence. Forces are scattered per
spring in a fixed serial order, so the same inputs give bitwise identical results.

The state travels in the named tuples below, grouped by what it describes; their field
names are the kernel's own variable names. ``ParticleBackend`` builds them.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from softgrasp.envs.physics.base import lift_velocity_at_phase
from softgrasp.envs.physics.particles.spring_forces import (
    nonlinear_spring_forces,
    spring_forces_batch,
    spring_forces_per_copy,
    spring_forces_single,
)

# Below this batch size the per-copy scalar spring loop beats the batch-vectorized one
# (docs/measurements.md, 'Particle kernel speed').
SIMD_MIN_BATCH = 4
DIVERGENCE_CAUSES = {
    1: "non-finite particle state",
    2: "particle speed above max_node_speed_m_s",
    3: "bounding box grew above max_bbox_growth times its start",
    4: "palm thrown beyond its travel limit or above max_node_speed_m_s",
}

# base.lift_velocity_at_phase compiled into the kernel: one definition of the arithmetic.
_lift_velocity_at_phase = numba.njit(inline="always")(lift_velocity_at_phase)


def plain(*groups: tuple) -> tuple:
    """The named tuples as plain tuples: numba types a plain tuple of arrays in C, a named
    one in Python, which costs ~6 us more per :func:`run_steps` call (docs/measurements.md,
    'Particle kernel speed')."""
    return tuple(map(tuple, groups))


class ParticleState(NamedTuple):
    pos: np.ndarray  # (3, N, B) positions, m
    vel: np.ndarray  # (3, N, B) velocities, m/s
    frc: np.ndarray  # (3, N, B) force scratch, N (overwritten every step)


class Springs(NamedTuple):
    si: np.ndarray  # (S,) int32 first particle of each spring
    sj: np.ndarray  # (S,) int32 second particle
    rest: np.ndarray  # (S,) rest lengths, m
    k: np.ndarray  # (S,) stiffness of each spring, N/m
    mu: np.ndarray  # (S,) damping of each spring (along it), N s/m: zero on all or on none
    tmp: np.ndarray  # (3, B) scratch of the batch-vectorized spring loop
    knee: np.ndarray  # (S,) length below which a spring stiffens, m; empty: linear
    k_extra: np.ndarray  # (S,) stiffness added below it, N/m
    yield_len: np.ndarray  # (S,) elastic stretch at which a spring yields, m; empty: elastic
    plastic: np.ndarray  # (S, B) rest-length change of each spring, m (written); (0, B) if elastic


class Environment(NamedTuple):
    """Gravity and the penalty contacts every particle feels."""

    masses: np.ndarray  # (N,) particle masses, kg
    gravity: float  # m/s^2 along -z
    kc: float  # Normal penalty stiffness, N/m
    cn: float  # Normal contact damping, N s/m
    kt: float  # Tangential stick-spring stiffness, N/m
    ct: float  # Tangential contact damping, N s/m
    mu_palm: float  # Coulomb coefficient of the palms
    mu_ground: float  # Coulomb coefficient of the ground


class Anchors(NamedTuple):
    """Stick-spring anchors of the contacts and whether each contact is on."""

    g_anchor: np.ndarray  # (2, N, B) x, y of each particle's ground anchor
    g_on: np.ndarray  # (N, B) uint8
    p_anchor: np.ndarray  # (2, 2, N, B) palm, (y, z relative to the lift), particle, copy
    p_on: np.ndarray  # (2, N, B) uint8


class Palms(NamedTuple):
    palm_x: np.ndarray  # (2, B) contact face x of each palm, m
    palm_v: np.ndarray  # (2, B) palm x velocity, m/s
    mode: np.ndarray  # (B,) int8: 0 position mode (move to target_x at speed), 1 force mode
    target_x: np.ndarray  # (2, B) position-mode targets, m
    palm_speed: np.ndarray  # (B,) position-mode speed of each palm, m/s
    f_from: np.ndarray  # (B,) force command at the start of the ramp, N
    f_to: np.ndarray  # (B,) force command at its end, N
    f_t0: float  # Start of the force ramp, s
    f_ramp: float  # Ramp duration, s (0: a step)
    palm_mass: float  # Virtual palm mass of force mode, kg
    palm_c: float  # Palm damping of force mode, N s/m


class Lift(NamedTuple):
    lift_z0: np.ndarray  # (B,) lift height at the start of the profile, m
    lift_dz: np.ndarray  # (B,) rise of the profile, m
    lift_t0: float  # Start of the profile, s
    lift_dur: float  # Duration of the profile, s (0: no profile yet)
    lift_z: np.ndarray  # (B,) lift height now, m (written)
    lift_v: np.ndarray  # (B,) lift velocity now, m/s (written)


class Sensing(NamedTuple):
    palm_f_raw: np.ndarray  # (2, B) contact normal sums of the palms this step, N (written)
    palm_f_filt: np.ndarray  # (2, B) their filtered readings, N
    ground_f_raw: np.ndarray  # (B,) ground normal sum this step, N (written)
    ground_f_filt: np.ndarray  # (B,) its filtered reading, N
    filt_alpha: float  # Filter gain per step (base.filter_coefficient)


class Limits(NamedTuple):
    vmax: float  # Largest particle or palm speed, m/s
    bbox_limit: float  # Largest bounding-box extent, m
    palm_limit: float  # Largest |palm x|, m


class Clock(NamedTuple):
    t0: float  # Simulated time of the first step, s
    dt: float  # Time step, s
    n_steps: int
    symplectic: bool  # symplectic Euler (v, then x with it) or explicit (x with the old v)


# The named tuple each argument of run_steps is.
RUN_STEPS_ARGS = {
    "state": ParticleState, "springs": Springs, "env": Environment, "anchors": Anchors,
    "palms": Palms, "lift": Lift, "sensing": Sensing, "limits": Limits, "clock": Clock,
}


@numba.njit(inline="always")
def _stick_slip(e1, e2, v1, v2, normal, mu_f, kt, ct):
    """Tangential force (f1, f2) of the stick spring and the offset (e1, e2) after slip."""
    t1 = -kt * e1
    t2 = -kt * e2
    limit = mu_f * normal
    limit2 = limit * limit
    # Compare squares: a sticking contact (the common case) needs no square root.
    mag2 = t1 * t1 + t2 * t2
    if mag2 > limit2:
        # Slip: drag the anchor so the spring force sits on the friction cone.
        scale = limit / math.sqrt(mag2)
        e1 *= scale
        e2 *= scale
        t1 *= scale
        t2 *= scale
    f1 = t1 - ct * v1
    f2 = t2 - ct * v2
    mag2 = f1 * f1 + f2 * f2
    if mag2 > limit2:
        scale = limit / math.sqrt(mag2)
        f1 *= scale
        f2 *= scale
    return f1, f2, e1, e2


# nogil: softgrasp.envs.physics.ragged steps several jobs at once from threads.
@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def run_steps(state, springs, env, anchors, palms, lift, sensing, limits, clock):
    """Advance every copy by ``clock.n_steps``; return (steps done, divergence code, copy,
    value). Code 0 means no divergence (:data:`DIVERGENCE_CAUSES` names the others).

    Each argument is one of the named tuples above or, faster, its :func:`plain` tuple.
    The arrays are updated in place; the scalars are read only.
    """
    n_batch = state[0].shape[2]
    if n_batch == 1:
        return _run_steps(state, springs, env, anchors, palms, lift, sensing, limits, clock, 1)
    if n_batch == 8:
        return _run_steps(state, springs, env, anchors, palms, lift, sensing, limits, clock, 8)
    return _run_steps(state, springs, env, anchors, palms, lift, sensing, limits, clock,
                      n_batch)


@numba.njit(cache=True, nogil=True, inline="always", error_model="numpy",
            fastmath={"contract"})
def _run_steps(state, springs, env, anchors, palms, lift, sensing, limits, clock, n_batch):
    """:func:`run_steps` for ``n_batch`` copies; inlined, so that a constant ``n_batch``
    gives loops of a known length."""
    # Unpacked in field order, each field under its own name (``RUN_STEPS_ARGS``; checked
    # by tests/test_particles.py).
    pos, vel, frc = state
    si, sj, rest, k, mu, tmp, knee, k_extra, yield_len, plastic = springs
    masses, gravity, kc, cn, kt, ct, mu_palm, mu_ground = env
    g_anchor, g_on, p_anchor, p_on = anchors
    palm_x, palm_v, mode, target_x, palm_speed, f_from, f_to, f_t0, f_ramp, palm_mass, palm_c = (
        palms
    )
    lift_z0, lift_dz, lift_t0, lift_dur, lift_z, lift_v = lift
    palm_f_raw, palm_f_filt, ground_f_raw, ground_f_filt, filt_alpha = sensing
    vmax, bbox_limit, palm_limit = limits
    t0, dt, n_steps, symplectic = clock
    n = pos.shape[1]
    vmax2 = vmax * vmax
    lo = np.empty((3, n_batch))
    hi = np.empty((3, n_batch))
    fastest2 = np.empty(n_batch)
    total2 = np.empty(n_batch)
    # Per particle, in the order the one-mass kernel computed them: the same bits.
    weight = np.empty(n)
    dt_m = np.empty(n)
    for i in range(n):
        weight[i] = masses[i] * gravity
        dt_m[i] = dt * (1.0 / masses[i])
    for step in range(n_steps):
        t = t0 + step * dt
        # Lift kinematics at t (minimum jerk, base.lift_profile) and palm x speeds.
        s = 1.0
        if lift_dur > 0.0:
            s = min(max((t - lift_t0) / lift_dur, 0.0), 1.0)
        for b in range(n_batch):
            lift_z[b] = lift_z0[b] + lift_dz[b] * s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
            if lift_dur > 0.0:
                lift_v[b] = _lift_velocity_at_phase(s, lift_dz[b], lift_dur)
            else:
                lift_v[b] = 0.0
            if mode[b] == 0:
                for p in range(2):
                    step_x = target_x[p, b] - palm_x[p, b]
                    cap = palm_speed[b] * dt
                    step_x = min(max(step_x, -cap), cap)
                    palm_v[p, b] = step_x / dt
        # Forces at t. Gravity and contacts first: they assign frc (no zeroing pass), then
        # the springs add to it.
        for b in range(n_batch):
            palm_f_raw[0, b] = 0.0
            palm_f_raw[1, b] = 0.0
            ground_f_raw[b] = 0.0
        for i in range(n):
            for b in range(n_batch):
                x = pos[0, i, b]
                y = pos[1, i, b]
                z = pos[2, i, b]
                vx = vel[0, i, b]
                vy = vel[1, i, b]
                vz = vel[2, i, b]
                fx = 0.0
                fy = 0.0
                fz = -weight[i]
                # Ground: normal +z, friction in x, y against a fixed anchor.
                pen = -z
                if pen > 0.0:
                    normal = max(kc * pen - cn * vz, 0.0)
                    if g_on[i, b] == 0:
                        g_anchor[0, i, b] = x
                        g_anchor[1, i, b] = y
                        g_on[i, b] = 1
                    f1, f2, e1, e2 = _stick_slip(
                        x - g_anchor[0, i, b], y - g_anchor[1, i, b], vx, vy,
                        normal, mu_ground, kt, ct,
                    )  # fmt: skip
                    g_anchor[0, i, b] = x - e1
                    g_anchor[1, i, b] = y - e2
                    fx += f1
                    fy += f2
                    fz += normal
                    ground_f_raw[b] += normal
                else:
                    g_on[i, b] = 0
                # Palms: palm 0 pushes +x, palm 1 pushes -x; friction in y and z relative
                # to the palm, which rides on the lift.
                zrel = z - lift_z[b]
                vzrel = vz - lift_v[b]
                for p in range(2):
                    sign = 1.0 - 2.0 * p
                    pen = sign * (palm_x[p, b] - x)
                    if pen > 0.0:
                        normal = max(kc * pen + cn * sign * (palm_v[p, b] - vx), 0.0)
                        if p_on[p, i, b] == 0:
                            p_anchor[p, 0, i, b] = y
                            p_anchor[p, 1, i, b] = zrel
                            p_on[p, i, b] = 1
                        f1, f2, e1, e2 = _stick_slip(
                            y - p_anchor[p, 0, i, b], zrel - p_anchor[p, 1, i, b], vy, vzrel,
                            normal, mu_palm, kt, ct,
                        )  # fmt: skip
                        p_anchor[p, 0, i, b] = y - e1
                        p_anchor[p, 1, i, b] = zrel - e2
                        fx += sign * normal
                        fy += f1
                        fz += f2
                        palm_f_raw[p, b] += normal
                    else:
                        p_on[p, i, b] = 0
                frc[0, i, b] = fx
                frc[1, i, b] = fy
                frc[2, i, b] = fz
        if n_batch >= SIMD_MIN_BATCH:
            spring_forces_batch(pos, vel, frc, si, sj, rest, k, mu, tmp, n_batch)
        elif n_batch == 1:
            spring_forces_single(pos, vel, frc, si, sj, rest, k, mu)
        else:
            spring_forces_per_copy(pos, vel, frc, si, sj, rest, k, mu)
        if knee.shape[0] > 0 or yield_len.shape[0] > 0:
            nonlinear_spring_forces(pos, frc, si, sj, rest, k, knee, k_extra, yield_len, plastic)
        # Integrate particles in one pass that also tracks the bounding box, the fastest
        # speed and a sum of squared speeds (non-finite as soon as any value is).
        for b in range(n_batch):
            for c in range(3):
                lo[c, b] = np.inf
                hi[c, b] = -np.inf
            fastest2[b] = 0.0
            total2[b] = 0.0
        for i in range(n):
            for b in range(n_batch):
                v2 = 0.0
                for c in range(3):
                    v_old = vel[c, i, b]
                    v_new = v_old + frc[c, i, b] * dt_m[i]
                    x_new = pos[c, i, b] + (v_new if symplectic else v_old) * dt
                    vel[c, i, b] = v_new
                    pos[c, i, b] = x_new
                    lo[c, b] = min(lo[c, b], x_new)
                    hi[c, b] = max(hi[c, b], x_new)
                    v2 += v_new * v_new
                fastest2[b] = max(fastest2[b], v2)
                total2[b] += v2
        # Palms along x: force mode integrates the virtual mass; position mode is kinematic.
        t_next = t + dt
        ramp = 1.0
        if f_ramp > 0.0:
            ramp = min(max((t_next - f_t0) / f_ramp, 0.0), 1.0)
        for b in range(n_batch):
            if mode[b] == 1:
                command = f_from[b] + (f_to[b] - f_from[b]) * ramp
                for p in range(2):
                    sign = 1.0 - 2.0 * p
                    acc = (sign * (command - palm_f_raw[p, b]) - palm_c * palm_v[p, b]) / palm_mass
                    if symplectic:
                        palm_v[p, b] += acc * dt
                        palm_x[p, b] += palm_v[p, b] * dt
                    else:
                        palm_x[p, b] += palm_v[p, b] * dt
                        palm_v[p, b] += acc * dt
            else:
                palm_x[0, b] += palm_v[0, b] * dt
                palm_x[1, b] += palm_v[1, b] * dt
            for p in range(2):
                palm_f_filt[p, b] += filt_alpha * (palm_f_raw[p, b] - palm_f_filt[p, b])
            ground_f_filt[b] += filt_alpha * (ground_f_raw[b] - ground_f_filt[b])
        # Divergence checks, every step (from the sums above: no extra pass).
        for b in range(n_batch):
            if not math.isfinite(total2[b]):
                return step + 1, 1, b, total2[b]
            if fastest2[b] > vmax2:
                return step + 1, 2, b, math.sqrt(fastest2[b])
            for c in range(3):
                extent = hi[c, b] - lo[c, b]
                if extent > bbox_limit:
                    return step + 1, 3, b, extent
            for p in range(2):
                if not (abs(palm_x[p, b]) <= palm_limit and abs(palm_v[p, b]) <= vmax):
                    return step + 1, 4, b, palm_x[p, b]
    return n_steps, 0, -1, 0.0
