"""A damping probe that measures: the closing-speed dependence of the palm force.

The paper (section III): deform the object at known rates, f_damped = f_sensed - f_spring,
fit mu. Here the gap closes by the same compression X at several constant speeds v; at one
compression x the force is f_spring(x) + c v, so one fit over all runs gives c, the
object's damping between the palms (N·s/m), the counterpart of the deformability D. For a
lattice whose springs share k and mu, c = D mu / k (benchmarks/bench_damping.py).

The motion (:func:`measure_damping`): reset, close to touch, preload in force mode, hold
the gap and lift the object clear of the ground (its friction slips and rings as the
object bulges: the main noise on the ground); one unfitted loading to X and back (a first
loading follows another curve), then the runs, each closing by X at speed v with smooth
speed ramps and reopening. A batch of one runs the speeds one after another as a
palindrome (fastest first and last: a slow drift cancels); a batch runs them side by side,
one copy each, commanding the gap every step so that each copy keeps its own speed, and
pools the copies (one object) into one fit. Only the constant-speed middles are fitted,
over the compressions every run covers.

The sensor's lag: the palm force is low-pass filtered, and at constant speed the reading
lags by the filter's time constant, which reads as a damping of -lag·D (2 ms x 1e4 N/m =
-20 N·s/m, tens to a thousand times the damping measured). So the fit low-passes its
regressors like the sensor: the lag is modelled, not fitted (:func:`sensor_model`); a
robot knows its own filter, so reading it is no leak.

Refusal: ``fit_ok`` is False, with a ``reason``, when the spring-damper model explains the
force poorly or when c is unstable or significantly negative; an estimate within
``zero_tolerance_n_s_per_m`` of zero is a valid "no measurable damping". The value is
always the raw estimate (NaN only where no fit could be made), never a clipped or silent 0.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from softgrasp.envs.model.lattice import Lattice
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.base import GraspBackend, filter_coefficient
from softgrasp.envs.rig.damping_fit import fit_damping
from softgrasp.envs.rig.probes import ProbeSettings
from softgrasp.envs.rig.trial import close_to_touch
from softgrasp.envs.util.validation import (
    NON_NEGATIVE,
    POSITIVE,
    Bounds,
    check_bool,
    check_range,
    validate_fields,
)


@dataclass(frozen=True)
class DampingProbeSettings:
    """The motion and the acceptance of the damping probe (SI units)."""

    speeds_m_s: tuple[float, ...] = (0.01, 0.03)
    """Closing speeds of the gap, one run each (at least two distinct)."""
    compression_m: float = 0.002
    """Compression X each run adds to the preload (capped by ``max_strain``)."""
    max_strain: float = 0.06
    """X is at most this fraction of the object's rest x-extent."""
    ramp_s: float = 0.02
    """Smooth speed ramp at each end of every run and reopening (:func:`_ramp_profile`)."""
    settle_taus: float = 5.0
    """Samples within this many sensor lags after a ramp are left out of the fit."""
    min_settle_s: float = 0.005
    reopen_speed_m_s: float = 0.06
    """Speed at which the gap reopens between runs (batch of one)."""
    between_runs_s: float = 0.01
    preload_weight_factor: float = 3.0
    """Preload force = this x the scale's weight (at least ProbeSettings.touch_force_n)."""
    preload_ramp_s: float = 0.1
    preload_settle_s: float = 0.03
    lift_height_m: float = 0.003
    """After the preload the lift raises the object this much off the ground (0: probe it
    on the ground); one the scale still feels is lowered again and probed on it."""
    lift_s: float = 0.15
    lift_hold_s: float = 0.03
    sensor_filter_tau_s: float | None = None
    """The palm-force filter's time constant, s; None: the backend's (:func:`sensor_model`)."""
    sensor_delay_steps: int | None = None
    """Steps the force reading is behind the gap; None: known per backend."""
    degree: int = 3
    """Degree of the spring part's polynomial in x (no constant: the blocks' offsets)."""
    blocks: int = 3
    """Each run's window is cut into this many compression blocks (:func:`fit_damping`)."""
    min_model_r_squared: float = 0.999
    max_relative_stderr: float = 0.15
    stderr_factor: float = 2.0
    """The verdict widens the blocks' standard error so (it is 2-4x low on the benchmark)."""
    zero_tolerance_n_s_per_m: float = 0.02
    """Estimates this close to zero read as no measurable damping."""
    palindrome: bool = True
    """Runs one after another: fastest first and last (module docstring)."""
    conditioning_runs: int = 1
    """Unfitted loadings to X and back before the runs."""
    per_step_control: bool | None = None
    """Command the gap every step (smooth ramps, per-copy speeds) or once per constant-speed
    piece (motor-driven palms re-plan from where they are: PyBullet); None: per step where
    the backend supports batching (the particle backend's kinematic palms)."""
    pool_copies: bool = True
    """Run the speeds side by side on the copies of a batch and fit them together."""

    def __post_init__(self) -> None:
        positive = ("compression_m", "ramp_s", "reopen_speed_m_s", "lift_s",
                    "max_relative_stderr", "stderr_factor")
        non_negative = ("settle_taus", "min_settle_s", "between_runs_s", "preload_weight_factor",
                        "preload_ramp_s", "preload_settle_s", "lift_hold_s",
                        "zero_tolerance_n_s_per_m")
        validate_fields(self, {
            **dict.fromkeys(positive, POSITIVE), **dict.fromkeys(non_negative, NON_NEGATIVE),
            "max_strain": Bounds(0.0, 1.0, False, False), "lift_height_m": Bounds(0.0, 0.1),
            "degree": Bounds(1, 6, integer=True), "blocks": Bounds(1, 50, integer=True),
            "conditioning_runs": Bounds(0, 10, integer=True),
            "min_model_r_squared": Bounds(0.0, 1.0),
        })
        if len(set(self.speeds_m_s)) < 2:
            raise ValueError(f"DampingProbeSettings.speeds_m_s={self.speeds_m_s!r} needs at"
                             " least two distinct speeds")
        for v in self.speeds_m_s:
            check_range("DampingProbeSettings.speeds_m_s", v, POSITIVE)
        if self.sensor_filter_tau_s is not None:
            check_range("DampingProbeSettings.sensor_filter_tau_s", self.sensor_filter_tau_s,
                        Bounds(0.0, 1.0))
        if self.sensor_delay_steps is not None:
            check_range("DampingProbeSettings.sensor_delay_steps", self.sensor_delay_steps,
                        Bounds(0, 10, integer=True))
        for name in ("pool_copies", "palindrome") + (
                () if self.per_step_control is None else ("per_step_control",)):
            check_bool(f"DampingProbeSettings.{name}", getattr(self, name))


@dataclass(frozen=True)
class DampingResult:
    """The fit f = a + g(x) + c·v over runs at several speeds; compatible with
    ``softgrasp.envs.rig.probes.DampingResult`` (its first five fields) plus the verdict."""

    damping_n_s_per_m: float
    """c, the raw estimate (may be negative; see ``fit_ok``)."""
    r_squared: float
    """R² of the damped part f - a - g(x) against c·v (as the paper's f_damped = mu v)."""
    rates_m_s: np.ndarray
    """Closing speed of each fitted run (in run order)."""
    damped_forces_n: np.ndarray
    """Mean damped force (sensed - spring part, lag modelled) of each run's window."""
    displacements_m: np.ndarray
    """Mean compression beyond the preload of each run's window."""
    fit_ok: bool = False
    reason: str = ""
    stderr_n_s_per_m: float = math.nan
    """Spread of c across compression blocks (std / sqrt(blocks))."""
    model_r_squared: float = math.nan
    """R² of the whole model f = a + g(x) + c v."""
    stiffness_n_per_m: float = math.nan
    """Slope of the spring part at the middle of the fitted compressions."""
    sensor_lag_s: float = 0.0
    """The sensor's lag at constant speed, s (:func:`sensor_model`)."""
    lag_correction_n_s_per_m: float = 0.0
    """lag x stiffness: what the sensor's lag alone would have taken off c, were it fitted."""
    samples: int = 0
    lifted: bool = False
    """Whether the runs were made with the object clear of the ground."""
    probe_time_s: float = 0.0
    """Simulated time of the probe from the reset, s."""
    wall_time_s: float = 0.0

    def info(self) -> dict[str, Any]:
        """Plain values for ``info["probe"]``."""
        return {
            "damping_n_s_per_m": self.damping_n_s_per_m, "damping_fit_ok": self.fit_ok,
            "damping_reason": self.reason, "damping_r_squared": self.r_squared,
            "damping_model_r_squared": self.model_r_squared, "damping_lifted": self.lifted,
            "damping_stderr_n_s_per_m": self.stderr_n_s_per_m,
            "damping_rates_m_s": self.rates_m_s.tolist(), "damping_sensor_lag_s": self.sensor_lag_s,
            "damping_probe_time_s": self.probe_time_s}


# -- the fit (pure: tested on synthetic data) -----------------------------------------------
def verdict(fit: dict[str, Any], cfg: DampingProbeSettings) -> tuple[bool, str]:
    """Whether a :func:`fit_damping` result is trusted, and why (or why not)."""
    c, r2 = fit["damping_n_s_per_m"], fit["model_r_squared"]
    se = cfg.stderr_factor * fit["stderr_n_s_per_m"]
    tol = cfg.zero_tolerance_n_s_per_m
    if not (math.isfinite(c) and math.isfinite(se)):
        return False, "non-finite estimate"
    if r2 < cfg.min_model_r_squared:
        return False, (f"spring-damper model explains the force poorly (R²={r2:.4g}"
                       f" < {cfg.min_model_r_squared:g})")
    if se > max(cfg.max_relative_stderr * abs(c), tol):
        return False, f"estimate unstable across compressions (c={c:.4g} ± {se:.2g} N·s/m)"
    if c < -max(3.0 * se, tol):
        return False, f"significantly negative damping (c={c:.4g} ± {se:.2g} N·s/m)"
    if abs(c) <= max(2.0 * se, tol):
        return True, f"no measurable damping (|c| within {max(2.0 * se, tol):.2g} N·s/m of 0)"
    return True, "ok"


# -- the motion -------------------------------------------------------------------------
def _ramp_profile(dt: float, distance: float, speed: float, ramp_s: float) -> np.ndarray:
    """Positions, one per step after the start, of a move by ``distance`` at ``speed`` with
    speed ramps of ``ramp_s`` at both ends, speed(u) = u - sin(2 pi u) / (2 pi) of the top
    speed at u = time / ramp_s: the acceleration starts and ends at zero."""
    ramp = min(ramp_s, distance / speed)
    total = distance / speed + ramp
    n = max(1, math.ceil(total / dt - 1e-9))
    tau = np.minimum(np.arange(1, n + 1) * dt, total)

    def ramp_up(s: np.ndarray) -> np.ndarray:  # distance covered s into the ramp
        u = s / ramp
        return speed * ramp * (u * u / 2.0 + (np.cos(2.0 * math.pi * u) - 1.0) / (4 * math.pi**2))

    pos = np.where(tau < ramp, ramp_up(np.minimum(tau, ramp)),
                   speed * ramp / 2.0 + speed * (tau - ramp))
    down = tau > total - ramp
    pos[down] = distance - ramp_up(np.maximum(total - tau[down], 0.0))
    return np.minimum(pos, distance)


def _schedule(b: int, dt: float, x_max: float, cfg: DampingProbeSettings,
              settle_s: float) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Commanded compression (N, B), one row per step, the run label of each sample (N, B)
    (-1 outside the fitted windows) and the speed of each run label."""
    speeds = list(cfg.speeds_m_s)
    pooled = cfg.pool_copies and b > 1
    if not pooled and cfg.palindrome:  # fast, ..., slow, ..., fast: a slow drift cancels
        speeds = sorted(speeds, reverse=True)
        speeds = speeds + speeds[-2::-1]
    n_rounds = math.ceil(len(speeds) / b) if pooled else len(speeds)
    back = _ramp_profile(dt, x_max, cfg.reopen_speed_m_s, cfg.ramp_s)
    reopen = np.concatenate([x_max - back, np.zeros(math.ceil(cfg.between_runs_s / dt - 1e-9))])
    # Conditioning: load to X and reopen, so every fitted run is a reloading from the same
    # reopened state (a first loading follows another curve where contacts slip).
    cond = np.concatenate([_ramp_profile(dt, x_max, cfg.reopen_speed_m_s, cfg.ramp_s), reopen])
    x_cols = [[cond] * cfg.conditioning_runs for _ in range(b)]
    l_cols = [[np.full(len(cond), -1)] * cfg.conditioning_runs for _ in range(b)]
    for k in range(n_rounds):
        runs = []
        for i in range(b):
            label = k * b + i if pooled else k
            v = speeds[label % len(speeds)]
            prof = _ramp_profile(dt, x_max, v, cfg.ramp_s)
            tt = np.arange(1, len(prof) + 1) * dt
            ramp = min(cfg.ramp_s, x_max / v)
            runs.append((prof, np.where((tt >= ramp + settle_s) & (tt <= tt[-1] - ramp),
                                        label, -1)))
        n = max(len(prof) for prof, _ in runs)
        last = k == n_rounds - 1
        for i, (prof, lab) in enumerate(runs):
            pad = n - len(prof)
            x_cols[i] += [prof, np.full(pad, x_max)] + ([] if last else [reopen])
            l_cols[i] += [lab, np.full(pad + (0 if last else len(reopen)), -1)]
    x = np.column_stack([np.concatenate(c) for c in x_cols])
    labels = np.column_stack([np.concatenate(c) for c in l_cols]).astype(int)
    return x, labels, [speeds[r % len(speeds)] for r in range(int(labels.max()) + 1)]


def sensor_model(backend: GraspBackend, cfg: DampingProbeSettings) -> tuple[float, int]:
    """(gain, delay): the palm force read after step n is y_n = y_{n-1} + gain (u_{n-delay} -
    y_{n-1}), u the force at the gap read after that step (:func:`lowpass`).

    Both backends filter so, gain = ``filter_coefficient(dt, force_filter_tau_s)`` of their
    settings: a lag of (1/gain - 1 + delay) dt at constant speed. The particle backend's
    force is that of the step's start, before the palms move: one step behind its gap
    (delay 1; lag max(tau, dt)); PyBullet reads both after the step (delay 0); a backend
    may say so with ``force_lags_gap_by_one_step``. No settings: read raw (gain 1, delay 0).
    """
    settings = getattr(backend, "settings", None)
    tau = cfg.sensor_filter_tau_s
    if tau is None:
        tau = getattr(settings, "force_filter_tau_s", 0.0)
    delay = cfg.sensor_delay_steps
    if delay is None:
        delay = int(getattr(backend, "force_lags_gap_by_one_step",
                            type(backend).__name__ == "ParticleBackend"))
    return filter_coefficient(float(backend.dt_s), float(tau)), int(delay)


def measure_damping(
    backend: GraspBackend,
    spec: ObjectSpec,
    settings: ProbeSettings | None = None,
    lattice: Lattice | None = None,
    *,
    damping: DampingProbeSettings | None = None,
    fused: bool = True,
) -> list[DampingResult]:
    """The damping probe (module docstring), one result per batch copy.

    ``settings`` gives the approach speed and the least preload force (``touch_force_n``);
    ``damping`` the probe's own motion and acceptance. ``fused``: with per-step control,
    hand the whole gap schedule to the backend's ``follow_gap_schedule`` where it has one
    (one kernel call, the same numbers bit for bit); False keeps the step-by-step loop.
    """
    cfg = settings or ProbeSettings()
    dcfg = damping or DampingProbeSettings()
    wall0 = time.perf_counter()
    rest = backend.reset(spec, lattice)
    b = backend.batch_size
    close_to_touch(backend, rest, cfg.approach_rate_m_s)
    preload = np.maximum(dcfg.preload_weight_factor * rest.ground_force_n, cfg.touch_force_n)
    backend.squeeze_force(preload, dcfg.preload_ramp_s)
    start = backend.advance(dcfg.preload_ramp_s + dcfg.preload_settle_s)
    backend.squeeze_gap(start.palm_gap_m, max(dcfg.speeds_m_s))  # hold the gap from here on
    lifted = bool(dcfg.lift_height_m > 0.0)
    if lifted:  # clear of the ground, whose friction slips and rings as the object bulges
        backend.lift_to(start.lift_z_m + dcfg.lift_height_m, dcfg.lift_s)
        up = backend.advance(dcfg.lift_s + dcfg.lift_hold_s)
        # Clear when the scale reads (almost) nothing; a soft object hangs lower than the lift.
        lifted = bool(np.all(up.ground_force_n <= 0.05 * rest.ground_force_n))
        if not lifted:  # it stayed down (too little grip): probe it on the ground
            backend.lift_to(start.lift_z_m, dcfg.lift_s)
        start = up if lifted else backend.advance(dcfg.lift_s + dcfg.lift_hold_s)
    gap0 = start.palm_gap_m.copy()
    width = rest.bbox_max_m[:, 0] - rest.bbox_min_m[:, 0]
    x_max = min(dcfg.compression_m, dcfg.max_strain * float(width.min()))
    dt = float(backend.dt_s)
    sensor = sensor_model(backend, dcfg)
    lag = (1.0 / sensor[0] - 1.0 + sensor[1]) * dt
    per_step = dcfg.per_step_control
    if per_step is None:  # kinematic palms follow a new target every step; motor-driven
        per_step = bool(getattr(backend, "supports_batching", True))  # ones need segments
    x_cmd, labels, run_speeds = _schedule(
        b, dt, x_max, dcfg if per_step else replace(dcfg, ramp_s=dt),
        max(dcfg.settle_taus * lag, dcfg.min_settle_s))
    n = len(x_cmd)
    t, gap, force = np.empty(n + 1), np.empty((n + 1, b)), np.empty((n + 1, b))
    t[0], gap[0], force[0] = start.time_s, gap0, start.squeeze_force_n
    top = max(dcfg.speeds_m_s + (dcfg.reopen_speed_m_s,))
    steps = np.diff(np.vstack([np.zeros((1, b)), x_cmd]), axis=0)
    follow = getattr(backend, "follow_gap_schedule", None) if fused and per_step else None
    if follow is not None:  # the loop below in one backend call, bit for bit
        rates = np.minimum(np.maximum(np.max(np.abs(steps), axis=1) / dt * (1.0 + 1e-9), 1e-9),
                           2.0 * top)
        t[1:], gap[1:], force[1:] = follow(gap0[None, :] - x_cmd, rates)
    for k in range(0 if follow is not None else n):
        if per_step:
            rate = float(np.max(np.abs(steps[k]))) / dt
            backend.squeeze_gap(gap0 - x_cmd[k], min(max(rate * (1.0 + 1e-9), 1e-9), 2.0 * top))
        elif k == 0 or not np.allclose(steps[k], steps[k - 1], rtol=1e-6, atol=1e-12):
            end = k  # one command to the end of this constant-speed piece
            while end + 1 < n and np.allclose(steps[end + 1], steps[k], rtol=1e-6, atol=1e-12):
                end += 1
            rate = float(np.max(np.abs(steps[k]))) / dt
            backend.squeeze_gap(gap0 - x_cmd[end], max(rate, 1e-9))
        s = backend.advance(dt)
        t[k + 1], gap[k + 1], force[k + 1] = s.time_s, s.palm_gap_m, s.squeeze_force_n
    x = gap0[None, :] - gap
    windows = np.vstack([np.full((1, b), -1), labels])
    done = (run_speeds, float(backend.time_s), time.perf_counter() - wall0, lifted)
    if dcfg.pool_copies and b > 1:  # one object: one fit over every copy's run
        return [_result(t, x, force, windows, sensor, lag, dcfg, *done)] * b
    return [_result(t, x[:, [i]], force[:, [i]], windows[:, [i]], sensor, lag, dcfg, *done)
            for i in range(b)]


def _result(t: np.ndarray, x: np.ndarray, f: np.ndarray, windows: np.ndarray,
            sensor: tuple[float, int], lag: float,
            cfg: DampingProbeSettings, run_speeds: list[float], probe_time: float,
            wall: float, lifted: bool) -> DampingResult:
    fit = fit_damping(t, x, f, windows, sensor, cfg.degree, cfg.blocks)
    times = {"sensor_lag_s": lag, "probe_time_s": probe_time, "wall_time_s": wall,
             "lifted": lifted}
    if isinstance(fit, str):
        empty = np.array([])
        return DampingResult(math.nan, math.nan, np.asarray(run_speeds), empty, empty, False,
                             fit, **times)
    ok, reason = verdict(fit, cfg)
    return DampingResult(**fit, fit_ok=ok, reason=reason, **times,
                         lag_correction_n_s_per_m=lag * fit["stiffness_n_per_m"])
