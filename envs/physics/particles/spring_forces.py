"""The Kelvin springs' forces, the particle kernel's inner loop, in three layouts.

Every spring s = (i, j) adds ``g d`` to particle i and ``-g d`` to particle j, with
d = x_j - x_i and g = [k (|d| - l0) + mu (v_rel . d)/|d|] / |d| (the paper's u_ij), k and mu
the spring's own (``k[s]``, ``mu[s]``: one value on every spring in the paper's model).
``mu[0]`` is zero only when every mu is (``state.allocate`` orders the springs so). The
forces are scattered in spring order, so the same inputs give bitwise identical results.
Which loop runs depends on the batch size B (``particle_kernel.SIMD_MIN_BATCH``):

| loop | B | why |
|---|---|---|
| :func:`spring_forces_batch` | >= 4 | one spring's B copies in a vectorized loop |
| :func:`spring_forces_per_copy` | 2, 3 | copy by copy, scalar: faster for a short batch |
| :func:`spring_forces_single` | 1 | the per-copy loop on flat rows, bit for bit |

The batch loop rounds ``k (|d| - l0) / |d|``; the other two ``(...) * (1 / |d|)``.

``particle_kernel.run_steps`` compiles these into itself, and numba's on-disk cache keys a
function on its own file only: after editing this file, delete ``envs/physics/__pycache__``
so that the kernel is compiled again with the edit.
"""

from __future__ import annotations

import math

import numba


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath={"contract"})
def spring_forces_batch(pos, vel, frc, si, sj, rest, k, mu, tmp, n_batch):
    """Add every Kelvin spring's force to frc (3, N, B), batch-innermost (B = ``n_batch``
    >= 4; inlined, so that the kernel's constant B = 8 gives loops of a known length).

    Per spring, the B copies' forces go to ``tmp`` first and are then scattered to both
    ends in separate loops: each loop then touches few arrays, so the compiler vectorizes
    it over the batch (docs/measurements.md, 'Particle kernel speed'). The scatter
    order is fixed (spring order): bitwise deterministic. The force is written as
    g d with g = [k (|d| - l0) + mu (v_rel . d)/|d|] / |d|, the paper's u_ij.
    """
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
        ks = k[s]
        ms = mu[s]
        if ms == 0.0:
            # Undamped objects (the spec default) need no velocities: fewer loads.
            for b in range(n_batch):
                dx = px[j, b] - px[i, b]
                dy = py[j, b] - py[i, b]
                dz = pz[j, b] - pz[i, b]
                length = math.sqrt(dx * dx + dy * dy + dz * dz)
                g = ks * (length - l0) / length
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
                g = (ks * (length - l0) + ms * dv * inv) * inv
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
def spring_forces_per_copy(pos, vel, frc, si, sj, rest, k, mu):
    """The same forces, copy by copy with a scalar loop: faster below ``SIMD_MIN_BATCH``."""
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
            g = (k[s] * (length - rest[s]) + mu[s] * dv * inv) * inv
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
def spring_forces_single(pos, vel, frc, si, sj, rest, k, mu):
    """:func:`spring_forces_per_copy` for a batch of one, bit for bit, on flat (N,) rows
    (1.15x faster), and without the velocities when mu = 0 (1.5x): there the damping term
    ``mu dv / |d|`` is a signed zero (velocities are finite: a non-finite one ends the run
    at the step it appears) and adding it changes no bit (docs/speed.md)."""
    n = pos.shape[1]
    p = pos.reshape((3, n))
    f = frc.reshape((3, n))
    px = p[0]
    py = p[1]
    pz = p[2]
    fx = f[0]
    fy = f[1]
    fz = f[2]
    if mu.shape[0] == 0 or mu[0] == 0.0:
        for s in range(si.shape[0]):
            i = si[s]
            j = sj[s]
            dx = px[j] - px[i]
            dy = py[j] - py[i]
            dz = pz[j] - pz[i]
            length = math.sqrt(dx * dx + dy * dy + dz * dz)
            inv = 1.0 / length
            g = (k[s] * (length - rest[s])) * inv
            gx = g * dx
            gy = g * dy
            gz = g * dz
            fx[i] += gx
            fy[i] += gy
            fz[i] += gz
            fx[j] -= gx
            fy[j] -= gy
            fz[j] -= gz
        return
    v = vel.reshape((3, n))
    vx = v[0]
    vy = v[1]
    vz = v[2]
    for s in range(si.shape[0]):
        i = si[s]
        j = sj[s]
        dx = px[j] - px[i]
        dy = py[j] - py[i]
        dz = pz[j] - pz[i]
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        inv = 1.0 / length
        dv = (vx[j] - vx[i]) * dx + (vy[j] - vy[i]) * dy + (
            vz[j] - vz[i]
        ) * dz
        g = (k[s] * (length - rest[s]) + mu[s] * dv * inv) * inv
        gx = g * dx
        gy = g * dy
        gz = g * dz
        fx[i] += gx
        fy[i] += gy
        fz[i] += gz
        fx[j] -= gx
        fy[j] -= gy
        fz[j] -= gz


@numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
def nonlinear_spring_forces(pos, frc, si, sj, rest, k, knee, k_extra, yield_len, plastic):
    """Add what strain stiffening and plastic yield (``envs/model/generic/spring_laws.py``)
    change in each spring's force, after the linear loop; a zero-length ``knee`` or
    ``yield_len`` turns its law off. ``plastic`` (S, B) holds each spring's rest-length
    change p and is updated in place: the elastic stretch l - l0 - p is kept within
    +-``yield_len`` (the return mapping), and the force gains -k p. Stiffening adds
    ``k_extra`` (l - knee - p) below ``knee + p``."""
    stiffening = knee.shape[0] > 0
    yielding = yield_len.shape[0] > 0
    px = pos[0]
    py = pos[1]
    pz = pos[2]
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
            g = 0.0
            p = 0.0
            if yielding:
                p = plastic[s, b]
                elastic = length - rest[s] - p
                if elastic > yield_len[s]:
                    p += elastic - yield_len[s]
                elif elastic < -yield_len[s]:
                    p += elastic + yield_len[s]
                plastic[s, b] = p
                g -= k[s] * p
            if stiffening:
                short = length - knee[s] - p
                if short < 0.0:
                    g += k_extra[s] * short
            if g != 0.0:
                g /= length
                fx[i, b] += g * dx
                fy[i, b] += g * dy
                fz[i, b] += g * dz
                fx[j, b] -= g * dx
                fy[j, b] -= g * dy
                fz[j, b] -= g * dz
