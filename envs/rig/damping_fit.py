"""The damping probe's fit (``softgrasp.envs.rig.damping_probe``): the force at equal
compression against the closing speed, with the sensor's low-pass filter applied to the
regressors, so the filter's lag is modelled rather than fitted as a negative damping."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.signal


def lowpass(u: np.ndarray, gain: float, delay: int = 0) -> np.ndarray:
    """The sensor's filter applied to ``u`` (N,), one sample per step: y_n = y_{n-1} +
    ``gain`` (u_{n-delay} - y_{n-1}), starting at rest at u_0 (:func:`sensor_model`)."""
    u = np.asarray(u, dtype=float)
    if delay:
        u = np.concatenate([np.full(delay, u[0]), u[:-delay]])
    if gain >= 1.0:
        return u.copy()
    return scipy.signal.lfilter([gain], [1.0, gain - 1.0], u, zi=[(1.0 - gain) * u[0]])[0]


def fit_damping(t: np.ndarray, x: np.ndarray, f: np.ndarray, windows: np.ndarray,
                sensor: tuple[float, int] = (1.0, 0), degree: int = 3, blocks: int = 3
                ) -> dict[str, Any] | str:
    """Fit f = a + g(x) + c v over the samples in ``windows``, in two stages.

    ``t`` (N,) one sample per step; ``x`` compression, ``f`` sensed force and ``windows``
    the run label (-1 outside the fitted windows), each (N, R), for R records of one object.
    Stage 1: f = g(x) + o_b, g a polynomial common to all runs, its regressors filtered like
    the sensor (``sensor``, :func:`sensor_model`), one offset o_b per block (each run's
    window cut into ``blocks`` by compression). Stage 2: o_b = a + c v_b, v_b the block's
    filtered closing speed, least squares over the blocks: the slope is c, and its standard
    error, from the blocks' scatter about the line, includes what differs from run to run (a
    repeated speed must read the same). Returns the fields of :class:`DampingResult` that
    the fit gives, or the reason why no fit could be made.
    """
    sel = windows >= 0
    runs = np.unique(windows[sel])
    if len(runs) < 2:
        return "the fitted windows hold a single run: no speed dependence to fit"
    lo = max(float(x[windows == r].min()) for r in runs)  # compressions every run covers
    hi = min(float(x[windows == r].max()) for r in runs)
    sel &= (x >= lo) & (x <= hi)
    if hi <= lo or sel.sum() < 4 * (degree + 2) * blocks:
        return f"too few samples where the constant-speed runs overlap ({int(sel.sum())})"
    scale = hi - lo
    v = np.vstack([np.zeros((1, x.shape[1])), np.diff(x, axis=0) / np.diff(t)[:, None]])
    polys, ys, block_ids, vf, xs, block_run = [], [], [], [], [], []
    n_blocks = 0
    for r in range(x.shape[1]):
        z = (x[:, r] - lo) / scale
        poly = np.column_stack([lowpass(z**p, *sensor) for p in range(1, degree + 1)])
        speed = lowpass(v[:, r], *sensor)
        for run in np.unique(windows[sel[:, r], r]):
            m = sel[:, r] & (windows[:, r] == run)
            cut = np.minimum((z[m] * blocks).astype(int), blocks - 1)
            for k in np.unique(cut):
                polys.append(poly[m][cut == k])
                ys.append(f[m, r][cut == k])
                vf.append(speed[m][cut == k])
                xs.append(x[m, r][cut == k])
                block_ids.append(np.full(int((cut == k).sum()), n_blocks))
                block_run.append(run)
                n_blocks += 1
    ids, y = np.concatenate(block_ids), np.concatenate(ys)
    dummies = np.zeros((len(y), n_blocks))
    dummies[np.arange(len(y)), ids] = 1.0
    a_mat = np.column_stack([np.vstack(polys), dummies])
    coef, *_ = np.linalg.lstsq(a_mat, y, rcond=None)
    offsets = coef[degree:]
    v_block = np.array([q.mean() for q in vf])
    if np.ptp(v_block) <= 0.0:
        return "every block was run at the same speed"
    design = np.column_stack([np.ones(n_blocks), v_block])
    (a0, c), *_ = np.linalg.lstsq(design, offsets, rcond=None)
    resid = offsets - design @ (a0, c)
    s2 = float(resid @ resid) / (n_blocks - 2) if n_blocks > 2 else math.inf
    stderr = math.sqrt(s2 / float(np.sum((v_block - v_block.mean()) ** 2)))
    spring = a_mat[:, :degree] @ coef[:degree]
    damped = y - spring - a0
    vf_all, x_all = np.concatenate(vf), np.concatenate(xs)
    block_run = np.asarray(block_run)  # the per-run means, in run order
    at = [np.isin(ids, np.flatnonzero(block_run == r)) for r in np.unique(block_run)]
    return {
        "damping_n_s_per_m": float(c), "stderr_n_s_per_m": stderr,
        "model_r_squared": _r2(y, spring + a0 + c * vf_all),
        "r_squared": _r2(offsets - a0, c * v_block),
        "stiffness_n_per_m": float(sum(p * coef[p - 1] * 0.5 ** (p - 1)
                                       for p in range(1, degree + 1)) / scale),
        "rates_m_s": np.array([vf_all[m].mean() for m in at]),
        "damped_forces_n": np.array([damped[m].mean() for m in at]),
        "displacements_m": np.array([x_all[m].mean() for m in at]), "samples": int(len(y)),
    }


def _r2(f: np.ndarray, pred: np.ndarray) -> float:
    ss_tot = float(np.sum((f - f.mean()) ** 2))
    return 1.0 - float(np.sum((f - pred) ** 2)) / ss_tot if ss_tot > 0 else 1.0
