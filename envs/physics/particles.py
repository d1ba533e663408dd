"""The paper's Kelvin particle system (section IV, Reznik–Laugier) on the two-palm rig, batched.

Model
-----
* Particles of mass m on the lattice; every spring s = (i, j) pulls particle i with
  ``u_ij = [k (|d| - l0) + mu (v_rel . d_hat)] d_hat``, d = x_j - x_i, v_rel = v_j - v_i
  (the paper's force with its damping term read as the relative speed along the spring).
  Gravity ``gravity_m_s2`` pulls every particle along -z.
* Ground z = 0 and two rigid flat palms normal to x (palm 0 faces +x from the -x side,
  palm 1 faces -x from the +x side; infinite in y and z). Each is a penalty contact:
  normal force ``N = max(0, k_c delta + c_n delta_dot)`` for a penetration delta > 0, and
  regularized Coulomb friction by a tangential **stick spring**: at first contact an anchor
  is laid at the particle; the tangential force is ``-k_t e - c_t v_t`` with e the offset
  from the anchor, capped at ``friction * N``; above the cap the anchor is dragged along so
  the spring sits on the cone (slip). Below the cap the particle sticks, so a static squeeze
  reproduces :func:`envs.physics.stiffness.static_stiffness_n_per_m` with penalty plates,
  and a lift is carried without creep. Palm friction is ``spec.friction``; the ground's is
  ``ParticleSettings.ground_friction`` (default: the same).
* Palms are kinematic along z: both ride on the lift, whose height follows
  :func:`envs.physics.base.lift_profile` after :meth:`ParticleBackend.lift_to`.
  Along x, displacement mode moves each palm toward its target at half the commanded gap
  rate, then holds it; force mode gives each palm a virtual mass M and damping c driven by
  ``F_cmd - F_contact`` (``M a = F_cmd - F_contact - c v``), so at rest the contact force
  equals the command. M = ``palm_mass_ratio`` x object mass (heavier than any face layer,
  so the palm is no stiffer a mode than a particle on its contact spring); c damps the palm
  on the estimated object stiffness 2 k n_face with ratio ``palm_damping_ratio``.
* Sensed palm force: the sum of contact normal forces on that palm, low-pass filtered
  (first order, time constant ``force_filter_s``; 0 reads it raw). The penalty contact
  rings at the contact frequency, far above anything the procedures resolve. The ground
  force is the ground's normal sum, filtered the same way.

Time step and contact stiffness (both derived from k and m, see :class:`ParticleSettings`)
----------------------------------------------------------------------------------------
Symplectic Euler on a damped oscillator x'' = -omega^2 x - gamma x' is stable while
``r^2 = (omega dt)^2 + 2 gamma dt < 4`` (its Jury criterion). For the whole system we bound
omega^2 by ``lambda_s + (k_c + k_t)/m`` (lambda_s: the largest eigenvalue of the lattice
stiffness matrix over m, computed at reset; a particle touching a palm and the ground at
once feels k_c along one axis and k_t along another) and gamma by the springs' damping
``lambda_s mu / k`` (their damping matrix is mu/k times their stiffness matrix) plus the
contact dampers ``(c_n + c_t)/m``. Measured on this model, r <= 1.96 was stable everywhere,
r = 2.11 blew up in some runs and r >= 2.27 in all undamped ones: the bound used is
r = 1.95 (``_MEASURED_STABLE_RATIO``).

* Contact stiffness: k_c is chosen so that at dt_ref = T0/10 = 0.1 sqrt(m/k) (the largest
  step design.md allows) r equals ``stability_ratio`` (1.8), ignoring the springs' own
  damping: k_c is about 180 k at the defaults (k_t = 0.25 k_c, contact damping ratio 0.1).
  Stiff enough that the penalty springs in series cost 1-3% of the rigid-plate D (3^3 to
  8^3 lattices), soft enough that contact never sets the step of an undamped object.
* Refused: ``dt_s`` above ``min(T0/10, the dt at which r = 1.95)``, with the bound in the
  message. Default: ``min(T0/10, the dt at which r = stability_ratio)``, i.e. T0/10 unless
  the object's own damping is strong.

Integrators: ``"symplectic"`` (default; v then x) and ``"explicit"`` (the paper's update:
x with the old v, then v). Measured on the free undamped 5^3 lattice at dt = T0/10 with
random velocities (benchmarks/bench_particles.py, tests/test_particles.py): symplectic
energy drift 9e-5 over 10^4 steps (the reading fluctuates by 7% because v lives half a
step off x, but does not grow); explicit Euler multiplies each mode's amplitude by
sqrt(1 + (omega dt)^2) per step, 7% for the highest mode, and blew up (a node above 5 m/s)
after 91 steps. Explicit is kept for comparison with the paper; it is usable only on
strongly damped objects.

Layout and speed: positions, velocities and forces are (3, N, B) float64 (component,
particle, batch), spring indices int32. The batch is innermost: one spring's index pair is
read once and the B copies are updated by a contiguous loop the compiler vectorizes
(measured ~2x over a copy-major loop at B >= 32; below ``_SIMD_MIN_BATCH`` copies a scalar
copy-major loop is faster and is used instead). The whole step (springs, contacts, palms,
integration, filters, divergence checks, every step) and many steps run inside one numba
function, single-threaded. Forces are scattered per spring in a fixed serial order, so
the same inputs give bitwise identical results.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import scipy.linalg
import scipy.sparse.linalg as spla

from envs.lattice import Lattice, discretize
from envs.objects import ObjectSpec
from envs.physics.base import GRAVITY_M_S2, Sensors, SimulationDiverged, as_batch
from envs.physics.stiffness import (
    assemble_stiffness,
    bottom_contact_set,
    ground_sag_m,
    plate_contact_sets,
)

INTEGRATORS = ("symplectic", "explicit")
# Largest r = sqrt((omega dt)^2 + 2 gamma dt) trusted, from the stability sweep of
# benchmarks/bench_particles.py --stability (3^3, 5^3, 8^3 cubes, mu = 0 and 0.05, squeezed,
# lifted and dropped for 0.2 s at dt = 1.0-1.4 T0/10; three runs whose rounding differed):
# every run with r <= 1.96 was stable; at r = 2.11 the undamped 3^3 and 5^3 cubes blew up
# in some runs; at r >= 2.27 every undamped cube did. The theory says 2.
_MEASURED_STABLE_RATIO = 1.95
# Matrices up to this many DOFs get a dense eigen-solve (ARPACK needs more than a few DOFs).
_DENSE_EIG_MAX_DOF = 600
# Relative tolerance of the sparse eigen-solve for lambda_s (it only sets a bound).
_EIG_TOL = 1e-6
# Steps are counted as ceil(duration / dt - this), so a duration of whole steps is not
# rounded up by one because of floating-point noise.
_STEP_ROUNDING = 1e-9
# Below this batch size the per-copy scalar spring loop beats the batch-vectorized one
# (measured: 1.5-2x at B = 1, even at B = 4, SIMD ahead from B = 8).
_SIMD_MIN_BATCH = 4
_DIVERGENCE_CAUSES = {
    1: "non-finite particle state",
    2: "particle speed above max_node_speed_m_s",
    3: "bounding box grew above max_bbox_growth times its start",
    4: "palm thrown beyond its travel limit or above max_node_speed_m_s",
}


def _check(name: str, value: float, low: float, high: float, low_open: bool = False) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value > low if low_open else value >= low) and value <= high
    if not ok:
        bracket = "(" if low_open else "["
        raise ValueError(
            f"{name}={value!r} is outside the allowed range {bracket}{low:g}, {high:g}]"
        )


@dataclass(frozen=True)
class ParticleSettings:
    """Numerical and rig settings of :class:`ParticleBackend` (SI units)."""

    stability_ratio: float = 1.8
    """Target r (module docstring) at dt = T0/10; sets the contact stiffness, (0, 1.95]."""
    tangential_stiffness_fraction: float = 0.25
    """Stick-spring stiffness k_t as a fraction of the normal penalty stiffness k_c."""
    contact_damping_ratio: float = 0.1
    """Damping ratio of one particle on its contact springs (c = 2 zeta sqrt(k m))."""
    palm_mass_ratio: float = 1.0
    """Virtual palm mass in force mode, as a multiple of the object's mass."""
    palm_damping_ratio: float = 1.0
    """Damping ratio of the force-mode palm on the estimated object stiffness."""
    force_filter_s: float = 0.002
    """Time constant of the first-order filter on sensed forces, s (0: raw)."""
    settle_s: float = 0.02
    """Simulated time reset() lets the object settle on the ground, s."""
    dynamic_settle_s: float = 0.3
    """Settling time at reset when the static sag cannot be solved (one resting particle)."""
    open_clearance_fraction: float = 0.25
    """reset() opens each palm this fraction of the object's x extent clear of it."""
    max_node_speed_m_s: float = 20.0
    """A particle (or palm) faster than this counts as a blow-up, m/s. 5 m/s (PyBullet's
    first sign of a blow-up) tripped on the settling transient of coarse, light lattices
    (a 33-particle 4.7 cm sphere reached 5.4 m/s for a millisecond and then settled); a
    real blow-up grows exponentially and passes 20 m/s within a few more steps."""
    max_bbox_growth: float = 1.5
    """A bounding-box extent above this multiple of the largest starting extent diverges."""
    max_palm_travel_factor: float = 4.0
    """A palm beyond (this x the object's largest extent + the open gap) from x=0 diverges."""
    ground_friction: float | None = None
    """Coulomb coefficient of the ground; None uses the spec's palm friction."""

    def __post_init__(self) -> None:
        _check("stability_ratio", self.stability_ratio, 0.0, _MEASURED_STABLE_RATIO, True)
        _check("tangential_stiffness_fraction", self.tangential_stiffness_fraction, 0.0, 10.0, True)
        _check("contact_damping_ratio", self.contact_damping_ratio, 0.0, 1.0)
        _check("palm_mass_ratio", self.palm_mass_ratio, 0.0, 1e3, True)
        _check("palm_damping_ratio", self.palm_damping_ratio, 0.0, 10.0, True)
        _check("force_filter_s", self.force_filter_s, 0.0, 1.0)
        _check("settle_s", self.settle_s, 0.0, 10.0)
        _check("dynamic_settle_s", self.dynamic_settle_s, 0.0, 10.0)
        _check("open_clearance_fraction", self.open_clearance_fraction, 0.0, 10.0, True)
        _check("max_node_speed_m_s", self.max_node_speed_m_s, 0.0, 1e6, True)
        _check("max_bbox_growth", self.max_bbox_growth, 1.0, 1e3, True)
        _check("max_palm_travel_factor", self.max_palm_travel_factor, 1.0, 1e3, True)
        if self.ground_friction is not None:
            _check("ground_friction", self.ground_friction, 0.0, 2.0)


# ---------------------------------------------------------------------------------------
# numba kernel
# ---------------------------------------------------------------------------------------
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


@numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
def _spring_forces(pos, vel, frc, si, sj, rest, k, mu, tmp):
    """Add every Kelvin spring's force to frc (3, N, B), batch-innermost (B >= 4).

    Per spring, the B copies' forces go to ``tmp`` first and are then scattered to both
    ends in separate loops: each loop then touches few arrays, so the compiler vectorizes
    it over the batch (measured 1.5-2x over one loop that scatters directly). The scatter
    order is fixed (spring order): bitwise deterministic. The force is written as
    g d with g = [k (|d| - l0) + mu (v_rel . d)/|d|] / |d|, the paper's u_ij.
    """
    n_batch = pos.shape[2]
    px = pos[0]
    py = pos[1]
    pz = pos[2]
    vx = vel[0]
    vy = vel[1]
    vz = vel[2]
    fx = frc[0]
    fy = frc[1]
    fz = frc[2]
    tx = tmp[0]
    ty = tmp[1]
    tz = tmp[2]
    for s in range(si.shape[0]):
        i = si[s]
        j = sj[s]
        l0 = rest[s]
        if mu == 0.0:
            # Undamped objects (the spec default) need no velocities: fewer loads.
            for b in range(n_batch):
                dx = px[j, b] - px[i, b]
                dy = py[j, b] - py[i, b]
                dz = pz[j, b] - pz[i, b]
                length = math.sqrt(dx * dx + dy * dy + dz * dz)
                g = k * (length - l0) / length
                tx[b] = g * dx
                ty[b] = g * dy
                tz[b] = g * dz
        else:
            for b in range(n_batch):
                dx = px[j, b] - px[i, b]
                dy = py[j, b] - py[i, b]
                dz = pz[j, b] - pz[i, b]
                length = math.sqrt(dx * dx + dy * dy + dz * dz)
                inv = 1.0 / length
                dv = (
                    (vx[j, b] - vx[i, b]) * dx
                    + (vy[j, b] - vy[i, b]) * dy
                    + (vz[j, b] - vz[i, b]) * dz
                )
                g = (k * (length - l0) + mu * dv * inv) * inv
                tx[b] = g * dx
                ty[b] = g * dy
                tz[b] = g * dz
        for b in range(n_batch):
            fx[i, b] += tx[b]
            fy[i, b] += ty[b]
            fz[i, b] += tz[b]
        for b in range(n_batch):
            fx[j, b] -= tx[b]
            fy[j, b] -= ty[b]
            fz[j, b] -= tz[b]


@numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
def _spring_forces_per_copy(pos, vel, frc, si, sj, rest, k, mu):
    """The same forces, copy by copy with a scalar loop: faster below ``_SIMD_MIN_BATCH``."""
    px = pos[0]
    py = pos[1]
    pz = pos[2]
    vx = vel[0]
    vy = vel[1]
    vz = vel[2]
    fx = frc[0]
    fy = frc[1]
    fz = frc[2]
    for b in range(pos.shape[2]):
        for s in range(si.shape[0]):
            i = si[s]
            j = sj[s]
            dx = px[j, b] - px[i, b]
            dy = py[j, b] - py[i, b]
            dz = pz[j, b] - pz[i, b]
            length = math.sqrt(dx * dx + dy * dy + dz * dz)
            inv = 1.0 / length
            dv = (vx[j, b] - vx[i, b]) * dx + (vy[j, b] - vy[i, b]) * dy + (
                vz[j, b] - vz[i, b]
            ) * dz
            g = (k * (length - rest[s]) + mu * dv * inv) * inv
            gx = g * dx
            gy = g * dy
            gz = g * dz
            fx[i, b] += gx
            fy[i, b] += gy
            fz[i, b] += gz
            fx[j, b] -= gx
            fy[j, b] -= gy
            fz[j, b] -= gz


@numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
def _run_steps(
    pos, vel, frc, si, sj, rest, k, mu, mass, gravity,
    kc, cn, kt, ct, mu_palm, mu_ground,
    g_anchor, g_on, p_anchor, p_on,
    palm_x, palm_v, mode, target_x, palm_speed,
    f_from, f_to, f_t0, f_ramp, palm_mass, palm_c,
    lift_z0, lift_dz, lift_t0, lift_dur, lift_z, lift_v,
    palm_f_raw, palm_f_filt, ground_f_raw, ground_f_filt, filt_alpha,
    t0, dt, n_steps, symplectic, vmax, bbox_limit, palm_limit, tmp,
):  # fmt: skip
    """Advance every copy by n_steps; return (steps done, divergence code, copy, value).

    Code 0 means no divergence. ``tmp`` is (3, B) scratch for the spring kernel.
    """
    n = pos.shape[1]
    n_batch = pos.shape[2]
    inv_m = 1.0 / mass
    vmax2 = vmax * vmax
    lo = np.empty((3, n_batch))
    hi = np.empty((3, n_batch))
    fastest2 = np.empty(n_batch)
    total2 = np.empty(n_batch)
    weight = mass * gravity
    dt_m = dt * inv_m
    for step in range(n_steps):
        t = t0 + step * dt
        # Lift kinematics at t (minimum jerk, base.lift_profile) and palm x speeds.
        s = 1.0
        if lift_dur > 0.0:
            s = min(max((t - lift_t0) / lift_dur, 0.0), 1.0)
        for b in range(n_batch):
            lift_z[b] = lift_z0[b] + lift_dz[b] * s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
            if lift_dur > 0.0:
                lift_v[b] = lift_dz[b] / lift_dur * 30.0 * s * s * (1.0 - s) * (1.0 - s)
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
                fz = -weight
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
        if n_batch >= _SIMD_MIN_BATCH:
            _spring_forces(pos, vel, frc, si, sj, rest, k, mu, tmp)
        else:
            _spring_forces_per_copy(pos, vel, frc, si, sj, rest, k, mu)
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
                    v_new = v_old + frc[c, i, b] * dt_m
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


# ---------------------------------------------------------------------------------------
# derived constants of one lattice
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Derived:
    lambda_s: float  # largest eigenvalue of the spring stiffness matrix / m, 1/s^2
    kc: float
    kt: float
    cn: float
    ct: float
    omega2: float
    gamma: float
    dt_ref: float
    n_face: int
    sag: np.ndarray | None


def _largest_stiffness_eigenvalue(lattice: Lattice) -> float:
    k = assemble_stiffness(lattice)
    if k.shape[0] <= _DENSE_EIG_MAX_DOF:
        return float(scipy.linalg.eigvalsh(k.toarray())[-1])
    return float(spla.eigsh(k, k=1, which="LA", tol=_EIG_TOL, return_eigenvectors=False)[0])


def _step_bound(omega2: float, gamma: float, ratio: float) -> float:
    """Largest dt with omega^2 dt^2 + 2 gamma dt <= ratio^2 (damped symplectic Euler)."""
    return (-gamma + math.sqrt(gamma * gamma + ratio * ratio * omega2)) / omega2


def _derive(lattice: Lattice, settings: ParticleSettings, gravity: float) -> _Derived:
    m = lattice.particle_mass_kg
    k = lattice.spring_stiffness_n_per_m
    lam_k = _largest_stiffness_eigenvalue(lattice)
    lambda_s = lam_k / m
    dt_ref = lattice.max_stable_dt_s()
    r = settings.stability_ratio
    frac = settings.tangential_stiffness_fraction
    zeta = settings.contact_damping_ratio
    # k_c = m q^2 with q solving (dt omega)^2 + 2 gamma dt = r^2 at dt_ref, where
    # omega^2 = lambda_s + (1 + frac) q^2 and the contact part of gamma is
    # 2 zeta (1 + sqrt(frac)) q. The springs' own damping is left out here: it lowers the
    # step of a strongly damped object rather than its contact stiffness.
    qa = dt_ref**2 * (1.0 + frac)
    qb = 4.0 * dt_ref * zeta * (1.0 + math.sqrt(frac))
    qc = dt_ref**2 * lambda_s - r * r
    if qc >= 0.0:
        raise ValueError(
            f"stability_ratio={r:g} leaves no room for contact: the lattice alone has"
            f" dt*omega = {dt_ref * math.sqrt(lambda_s):.3g} at T0/10; raise stability_ratio"
        )
    q = (-qb + math.sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa)
    kc = m * q * q
    kt = frac * kc
    cn = 2.0 * zeta * math.sqrt(kc * m)
    ct = 2.0 * zeta * math.sqrt(kt * m)
    omega2 = lambda_s + (kc + kt) / m
    # The springs' damping matrix is (mu / k) times their stiffness matrix (same geometry).
    gamma = lambda_s * lattice.spring_damping_n_s_per_m / k + (cn + ct) / m
    minus, plus = plate_contact_sets(lattice)
    sag = ground_sag_m(lattice, gravity, kc, kt) if gravity > 0.0 else None
    return _Derived(
        lambda_s, kc, kt, cn, ct, omega2, gamma, dt_ref, int(min(len(minus), len(plus))), sag
    )


def _same_lattice(a: Lattice, b: Lattice) -> bool:
    return a is b or (
        a.spec == b.spec
        and a.points.shape == b.points.shape
        and a.springs.shape == b.springs.shape
        and a.spring_damping_n_s_per_m == b.spring_damping_n_s_per_m
        and a.spring_stiffness_n_per_m == b.spring_stiffness_n_per_m
        and a.particle_mass_kg == b.particle_mass_kg
        and np.array_equal(a.points, b.points)
        and np.array_equal(a.springs, b.springs)
    )


class ParticleBackend:
    """The paper's particle system on the two-palm rig; implements ``GraspBackend``.

    Args:
        batch_size: B independent copies of one object, each with its own commands.
        dt_s: time step in s; None picks the default (module docstring). A step above
            ``min(T0/10, the measured stable bound)`` raises ``ValueError`` at reset.
        integrator: ``"symplectic"`` (default) or ``"explicit"`` (the paper's update).
        gravity_m_s2: gravity along -z; 0 for tests of the free lattice.
        settings: the numerical settings, :class:`ParticleSettings`.

    The step and contact stiffness depend on the lattice, so they are fixed at
    :meth:`reset`; ``dt_s`` reads the step in force. After ``SimulationDiverged`` the state
    is left where it blew up: call :meth:`reset` before using the backend again.
    """

    def __init__(
        self,
        batch_size: int = 1,
        dt_s: float | None = None,
        integrator: str = "symplectic",
        gravity_m_s2: float = GRAVITY_M_S2,
        settings: ParticleSettings | None = None,
    ) -> None:
        if not isinstance(batch_size, (int, np.integer)) or isinstance(batch_size, bool) or (
            batch_size < 1
        ):
            raise ValueError(f"batch_size={batch_size!r} must be a positive integer")
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator={integrator!r} is unknown; allowed: {INTEGRATORS}")
        if dt_s is not None:
            _check("dt_s", dt_s, 0.0, math.inf, True)
        _check("gravity_m_s2", gravity_m_s2, 0.0, 1e3)
        self._batch = int(batch_size)
        self._dt_request = dt_s
        self._integrator = integrator
        self._gravity = float(gravity_m_s2)
        self.settings = settings if settings is not None else ParticleSettings()
        self._lattice: Lattice | None = None
        self._derived: _Derived | None = None
        self._dt = float("nan")
        self._steps = 0

    # -- protocol properties ----------------------------------------------------------------
    @property
    def batch_size(self) -> int:
        return self._batch

    @property
    def dt_s(self) -> float:
        """The time step in force (NaN before the first reset)."""
        return self._dt

    @property
    def time_s(self) -> float:
        return self._steps * self._dt

    @property
    def lattice(self) -> Lattice:
        self._require_reset()
        assert self._lattice is not None
        return self._lattice

    @property
    def contact_stiffness_n_per_m(self) -> tuple[float, float]:
        """(normal k_c, tangential k_t) penalty stiffness of every contact, N/m."""
        d = self._require_reset()
        return d.kc, d.kt

    @property
    def max_dt_s(self) -> float:
        """The largest step this lattice accepts: min(T0/10, the measured stable bound)."""
        d = self._require_reset()
        return min(d.dt_ref, _step_bound(d.omega2, d.gamma, _MEASURED_STABLE_RATIO))

    def stability_ratio(self) -> float:
        """r = sqrt((omega dt)^2 + 2 gamma dt) of the step in force (module docstring)."""
        d = self._require_reset()
        return math.sqrt(d.omega2 * self._dt**2 + 2.0 * d.gamma * self._dt)

    # -- world ------------------------------------------------------------------------------
    def reset(self, spec: ObjectSpec, lattice: Lattice | None = None) -> Sensors:
        """Object at rest on the ground (the linear static sag under gravity, then
        ``settle_s`` simulated), palms open ``open_clearance_fraction`` of its width clear,
        lift at 0, time 0. The lattice defaults to ``discretize(spec)`` (reused while the
        spec is unchanged); the derived constants are cached per lattice."""
        if lattice is None:
            lattice = (
                self._lattice
                if self._lattice is not None and self._lattice.spec == spec
                else discretize(spec)
            )
        elif lattice.spec != spec:
            raise ValueError("lattice.spec differs from spec: pass the lattice of this spec")
        if self._lattice is None or self._derived is None or not _same_lattice(
            lattice, self._lattice
        ):
            self._derived = _derive(lattice, self.settings, self._gravity)
        self._lattice = lattice
        d = self._derived
        bound = min(d.dt_ref, _step_bound(d.omega2, d.gamma, _MEASURED_STABLE_RATIO))
        if self._dt_request is not None:
            if self._dt_request > bound:
                raise ValueError(
                    f"dt_s={self._dt_request:g} exceeds the stable bound {bound:g} s of this"
                    f" lattice (min of T0/10 = {d.dt_ref:g} s and the contact bound"
                    f" {_step_bound(d.omega2, d.gamma, _MEASURED_STABLE_RATIO):g} s);"
                    " use a smaller dt_s or None"
                )
            self._dt = float(self._dt_request)
        else:
            self._dt = min(d.dt_ref, _step_bound(d.omega2, d.gamma, self.settings.stability_ratio))
        self._allocate(lattice)
        # Without a static sag (an object resting on one particle) it settles dynamically,
        # which takes longer than trimming the sag's residual.
        settle = self.settings.settle_s if d.sag is not None else self.settings.dynamic_settle_s
        self._run(int(math.ceil(settle / self._dt - _STEP_ROUNDING)))
        self._steps = 0
        return self.sensors()

    def _allocate(self, lattice: Lattice) -> None:
        d = self._derived
        assert d is not None
        n, b = lattice.num_particles, self._batch
        rest_pos = lattice.points if d.sag is None else lattice.points + d.sag
        self._pos = np.ascontiguousarray(np.broadcast_to(rest_pos.T[:, :, None], (3, n, b)))
        self._vel = np.zeros((3, n, b))
        self._frc = np.zeros((3, n, b))
        self._si = np.ascontiguousarray(lattice.springs[:, 0], dtype=np.int32)
        self._sj = np.ascontiguousarray(lattice.springs[:, 1], dtype=np.int32)
        self._rest = np.ascontiguousarray(lattice.rest_lengths, dtype=np.float64)
        self._tmp = np.zeros((3, b))
        # The static sag was solved with the bottom layer tied to anchors at rest: lay them.
        self._g_anchor = np.ascontiguousarray(
            np.broadcast_to(lattice.points[:, :2].T[:, :, None], (2, n, b))
        )
        self._g_on = np.zeros((n, b), dtype=np.uint8)
        if d.sag is not None:
            self._g_on[bottom_contact_set(lattice)] = 1
        self._p_anchor = np.zeros((2, 2, n, b))
        self._p_on = np.zeros((2, n, b), dtype=np.uint8)
        width = float(np.ptp(lattice.points[:, 0]))
        self._extent = float(np.ptp(lattice.points, axis=0).max())
        gap = width * (1.0 + 2.0 * self.settings.open_clearance_fraction)
        self._palm_x = np.empty((2, b))
        self._palm_v = np.zeros((2, b))
        self._mode = np.zeros(b, dtype=np.int8)
        self._target_x = np.empty((2, b))
        self._palm_speed = np.zeros(b)
        self._f_from = np.zeros(b)
        self._f_to = np.zeros(b)
        self._f_t0 = 0.0
        self._f_ramp = 0.0
        self._lift_z0 = np.zeros(b)
        self._lift_dz = np.zeros(b)
        self._lift_t0 = 0.0
        self._lift_dur = 0.0
        self._lift_z = np.zeros(b)
        self._lift_v = np.zeros(b)
        self._palm_f_raw = np.zeros((2, b))
        self._palm_f = np.zeros((2, b))
        self._ground_f_raw = np.zeros(b)
        # Start the ground reading at the weight: the sag solve already carries it.
        weight = lattice.spec.mass_kg * self._gravity if d.sag is not None else 0.0
        self._ground_f = np.full(b, weight)
        self._palm_limit = 0.0
        self._steps = 0
        self.open_palms(gap)
        m_obj = lattice.particle_mass_kg * n
        self._palm_mass = self.settings.palm_mass_ratio * m_obj
        k_est = 2.0 * lattice.spring_stiffness_n_per_m * max(d.n_face, 1)
        self._palm_c = 2.0 * self.settings.palm_damping_ratio * math.sqrt(self._palm_mass * k_est)

    def _require_reset(self) -> _Derived:
        if self._derived is None or self._lattice is None:
            raise RuntimeError("call reset(spec) before using the backend")
        return self._derived

    # -- commands ---------------------------------------------------------------------------
    def open_palms(self, gap_m: float | np.ndarray) -> None:
        """Place the palms ``gap_m`` apart at once (position mode); their contacts restart."""
        d = self._require_reset()
        del d
        gap = as_batch(gap_m, self._batch, "gap_m")
        if np.any(gap <= 0):
            raise ValueError(f"gap_m={gap_m!r} must be positive")
        self._palm_x[0] = -gap / 2.0
        self._palm_x[1] = gap / 2.0
        self._target_x[:] = self._palm_x
        self._palm_v[:] = 0.0
        self._mode[:] = 0
        self._p_on[:] = 0
        limit = self.settings.max_palm_travel_factor * self._extent + float(gap.max())
        self._palm_limit = max(self._palm_limit, limit)

    def squeeze_force(self, force_n: float | np.ndarray, ramp_s: float) -> None:
        """Force mode: ramp each palm's command linearly from the present one (or, coming
        from position mode, the present sensed force) to ``force_n`` over ``ramp_s``.

        A palm not yet touching closes at about F / c (the palm damping), so close the
        palms to touch first (as the procedures do) rather than from far open."""
        self._require_reset()
        force = as_batch(force_n, self._batch, "force_n")
        if np.any(force < 0):
            raise ValueError(f"force_n={force_n!r} must be >= 0 (each palm pushes inward)")
        _check("ramp_s", ramp_s, 0.0, math.inf)
        current = self._current_command()
        self._f_from = np.where(self._mode == 1, current, self._palm_f.mean(axis=0))
        self._f_to = force
        self._f_t0 = self.time_s
        self._f_ramp = float(ramp_s)
        if np.any(self._mode == 0):
            self._palm_v[:, self._mode == 0] = 0.0
        self._mode[:] = 1

    def _current_command(self) -> np.ndarray:
        ramp = 1.0
        if self._f_ramp > 0.0:
            ramp = min(max((self.time_s - self._f_t0) / self._f_ramp, 0.0), 1.0)
        return self._f_from + (self._f_to - self._f_from) * ramp

    def squeeze_gap(self, gap_m: float | np.ndarray, rate_m_s: float) -> None:
        """Position mode: each palm moves at ``rate_m_s / 2`` to its target, then holds."""
        self._require_reset()
        gap = as_batch(gap_m, self._batch, "gap_m")
        if np.any(gap <= 0):
            raise ValueError(f"gap_m={gap_m!r} must be positive")
        _check("rate_m_s", rate_m_s, 0.0, self.settings.max_node_speed_m_s, True)
        self._target_x[0] = -gap / 2.0
        self._target_x[1] = gap / 2.0
        self._palm_speed[:] = rate_m_s / 2.0
        self._mode[:] = 0

    def lift_to(self, height_m: float | np.ndarray, duration_s: float) -> None:
        """Both palms rise from the present lift height to ``height_m`` (minimum jerk)."""
        self._require_reset()
        height = as_batch(height_m, self._batch, "height_m")
        _check("duration_s", duration_s, 0.0, math.inf, True)
        self._lift_z0 = self._lift_z.copy()
        self._lift_dz = height - self._lift_z
        self._lift_t0 = self.time_s
        self._lift_dur = float(duration_s)

    # -- stepping ---------------------------------------------------------------------------
    def advance(self, duration_s: float) -> Sensors:
        """Simulate ``duration_s`` rounded up to whole steps; raises ``SimulationDiverged``."""
        self._require_reset()
        _check("duration_s", duration_s, 0.0, math.inf)
        self._run(int(math.ceil(duration_s / self._dt - _STEP_ROUNDING)))
        return self.sensors()

    def step(self, n_steps: int = 1) -> None:
        """Advance exactly ``n_steps`` time steps (for tests and benchmarks)."""
        self._require_reset()
        self._run(int(n_steps))

    def _run(self, n_steps: int) -> None:
        if n_steps <= 0:
            return
        d = self._derived
        lat = self._lattice
        assert d is not None and lat is not None
        tau = self.settings.force_filter_s
        alpha = 1.0 if tau == 0.0 else min(1.0, self._dt / tau)
        mu_ground = (
            lat.spec.friction if self.settings.ground_friction is None
            else self.settings.ground_friction
        )
        done, code, copy, value = _run_steps(
            self._pos, self._vel, self._frc, self._si, self._sj, self._rest,
            lat.spring_stiffness_n_per_m, lat.spring_damping_n_s_per_m,
            lat.particle_mass_kg, self._gravity,
            d.kc, d.cn, d.kt, d.ct, lat.spec.friction, mu_ground,
            self._g_anchor, self._g_on, self._p_anchor, self._p_on,
            self._palm_x, self._palm_v, self._mode, self._target_x, self._palm_speed,
            self._f_from, self._f_to, self._f_t0, self._f_ramp, self._palm_mass,
            self._palm_c, self._lift_z0, self._lift_dz, self._lift_t0, self._lift_dur,
            self._lift_z, self._lift_v,
            self._palm_f_raw, self._palm_f, self._ground_f_raw, self._ground_f, alpha,
            self.time_s, self._dt, n_steps, self._integrator == "symplectic",
            self.settings.max_node_speed_m_s,
            self.settings.max_bbox_growth * self._extent, self._palm_limit,
            self._tmp,
        )  # fmt: skip
        self._steps += int(done)
        if code != 0:
            raise SimulationDiverged(
                self.time_s, f"{_DIVERGENCE_CAUSES[int(code)]} (copy {copy}, value {value:.4g})"
            )

    # -- reading ----------------------------------------------------------------------------
    def sensors(self) -> Sensors:
        """The present readings of every copy (:class:`envs.physics.base.Sensors`)."""
        self._require_reset()
        pos = self._pos
        return Sensors(
            time_s=self.time_s,
            palm_force_n=self._palm_f.T.copy(),
            palm_x_m=self._palm_x.T.copy(),
            lift_z_m=self._lift_z.copy(),
            lowest_z_m=pos[2].min(axis=0),
            centroid_m=pos.mean(axis=1).T.copy(),
            bbox_min_m=pos.min(axis=1).T.copy(),
            bbox_max_m=pos.max(axis=1).T.copy(),
            ground_force_n=self._ground_f.copy(),
        )

    def positions_m(self) -> np.ndarray:
        """(B, N, 3) particle positions, m (a copy)."""
        self._require_reset()
        return np.ascontiguousarray(self._pos.transpose(2, 1, 0))

    def velocities_m_s(self) -> np.ndarray:
        """(B, N, 3) particle velocities, m/s (a copy)."""
        self._require_reset()
        return np.ascontiguousarray(self._vel.transpose(2, 1, 0))

    def set_state(self, positions_m: np.ndarray, velocities_m_s: np.ndarray) -> None:
        """Overwrite the particle state with (B, N, 3) or (N, 3) arrays; contacts restart.

        For tests and diagnostics (an object placed in free space, a stretched state).
        """
        self._require_reset()
        shape = (self._batch, self._pos.shape[1], 3)
        for name, arr in (("positions_m", positions_m), ("velocities_m_s", velocities_m_s)):
            a = np.asarray(arr, dtype=float)
            if a.shape not in (shape, shape[1:]) or not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be finite with shape {shape} or {shape[1:]}")
        pos = np.broadcast_to(np.asarray(positions_m, dtype=float), shape)
        vel = np.broadcast_to(np.asarray(velocities_m_s, dtype=float), shape)
        self._pos[:] = pos.transpose(2, 1, 0)
        self._vel[:] = vel.transpose(2, 1, 0)
        self._g_on[:] = 0
        self._p_on[:] = 0

    def kinetic_energy_j(self) -> np.ndarray:
        """(B,) kinetic energy of the particles, J."""
        self._require_reset()
        return 0.5 * self.lattice.particle_mass_kg * (self._vel**2).sum(axis=(0, 1))

    def spring_energy_j(self) -> np.ndarray:
        """(B,) elastic energy stored in the springs, sum of k (|d| - l0)^2 / 2, J."""
        lat = self.lattice
        d = self._pos[:, self._sj, :] - self._pos[:, self._si, :]
        stretch = np.sqrt((d**2).sum(axis=0)) - lat.rest_lengths[:, None]
        return 0.5 * lat.spring_stiffness_n_per_m * (stretch**2).sum(axis=0)

    def cache_key(self) -> str:
        """Everything besides the object that changes results (for the oracle's cache)."""
        return (
            f"{type(self).__name__}(dt_s={self._dt_request!r}, integrator={self._integrator!r},"
            f" gravity_m_s2={self._gravity!r}, settings={self.settings!r})"
        )

    def close(self) -> None:
        """Release the state arrays; safe to call twice."""
        self._lattice = None
        self._derived = None


__all__ = ["INTEGRATORS", "ParticleBackend", "ParticleSettings"]
