"""A gap schedule followed inside the kernel: one call for what was one Python round trip
per time step.

The damping probe (``softgrasp.envs.rig.damping_probe``) commands the palm gap every step: at step k
``squeeze_gap(gap[k], rate[k])`` then ``advance(dt)``, and it reads the gap and the squeeze
force after each step. From Python that cost about 50 us a step (the round trip, the
commands' checks and a ``Sensors``), many times a 30-particle step itself (docs/speed.md).
:func:`run_gap_schedule` does the same in one numba call: per step it writes the very
fields ``ParticleBackend.squeeze_gap`` writes (targets, speed, position mode), runs one
step through the very ``run_steps`` code with the clock a one-step ``advance`` passes
(t0 = steps x dt, computed here without fast-math so it is Python's product), and records
the palms' x and filtered forces. The per-step commands are computed by numpy with the
same element-wise operations the Python loop applies to each row, so the whole is bit for
bit the loop (tests/test_gap_schedule.py).
"""

from __future__ import annotations

import numba
import numpy as np

from softgrasp.envs.physics.particles import kernel


@numba.njit(cache=True, nogil=True)
def run_gap_schedule(state, springs, env, anchors, palms, lift, sensing, limits,
                     steps0, dt, symplectic, target0, target1, speed, rec_x, rec_f):
    """Follow the schedule (module docstring): step k moves palm 0 toward ``target0[k]``
    and palm 1 toward ``target1[k]`` ((n, B) each) at ``speed[k]`` (n,), one step, then
    stores ``palm_x`` and ``palm_f_filt`` (each (2, B)) in ``rec_x[k]`` and ``rec_f[k]``
    transposed ((B, 2), the layout of ``Sensors``).

    The groups are :func:`particle_kernel.plain` tuples. Returns ``run_steps``'s four
    results over the whole schedule: steps done (k + 1 at a divergence in step k), the
    divergence code, copy and value.
    """
    palm_x = palms[0]
    mode = palms[2]
    target_x = palms[3]
    palm_speed = palms[4]
    palm_f_filt = sensing[1]
    n_batch = palm_x.shape[1]
    for k in range(speed.shape[0]):
        for b in range(n_batch):
            target_x[0, b] = target0[k, b]
            target_x[1, b] = target1[k, b]
            palm_speed[b] = speed[k]
            mode[b] = 0
        t0 = float(steps0 + k) * dt
        done, code, copy, value = kernel.run_steps(state, springs, env, anchors, palms, lift,
                                                   sensing, limits, (t0, dt, 1, symplectic))
        if code != 0:
            return k + done, code, copy, value
        for p in range(2):
            for b in range(n_batch):
                rec_x[k, b, p] = palm_x[p, b]
                rec_f[k, b, p] = palm_f_filt[p, b]
    return speed.shape[0], 0, -1, 0.0


def schedule_commands(gaps_m: np.ndarray, rates_m_s: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(target0, target1, speed): what ``squeeze_gap(gaps_m[k], rates_m_s[k])`` writes,
    row by row, as the same element-wise operations on the whole arrays."""
    gaps = np.ascontiguousarray(gaps_m, dtype=float)
    return (np.ascontiguousarray(-gaps / 2.0), np.ascontiguousarray(gaps / 2.0),
            np.ascontiguousarray(np.asarray(rates_m_s, dtype=float) / 2.0))
