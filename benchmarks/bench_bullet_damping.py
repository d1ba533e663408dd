"""Why the damping probe refuses on PyBullet (docs/bullet_backend.md, 'The damping probe').

    python benchmarks/bench_bullet_damping.py

A 4 cm material cube (E = 200 kPa) at three retardation times, probed on both backends
with the default speeds and with speeds scaled down until every run's constant-speed
window is longer than ``MIN_WINDOW_S`` on Bullet. For each: the fitted windows' lengths
(X / v - ramp - settle, the settle being ``settle_taus`` times the force filter's lag), the
estimate, the Kelvin truth tau D (D the static solve) and the fit's verdict.

    python benchmarks/bench_bullet_damping.py --oscillate

Where the damping goes on Bullet: the same cube, preloaded, its gap driven sinusoidally
(``OSCILLATION_AMPLITUDE_M``, six cycles, the first left out) with the force filter off, at
two frequencies and two steps. A least-squares fit of the raw palm force against the
measured compression x and its rate, f = f0 + D x + c x', gives the c the palms feel (an
acceleration term is left out: at one frequency it is x times -omega², and the object's
inertia, m omega² ~ 30 N/m, is well under D). Beside it, the Kelvin truth tau D and
Bullet's own: Bullet damps every link, its bending links too, with the one
``springDampingStiffness`` (``btDeformableMassSpringForce``), so its damper network solved
statically gives mu D_links(1) (``bullet_damping_n_s_per_m``). The particle rows are the
control.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import dataclasses  # noqa: E402
import math  # noqa: E402

import numpy as np  # noqa: E402

from softgrasp.envs.model.lattice import discretize  # noqa: E402
from softgrasp.envs.model.objects import ObjectSpec  # noqa: E402
from softgrasp.envs.model.stiffness import static_stiffness_n_per_m  # noqa: E402
from softgrasp.envs.physics import make_backend  # noqa: E402
from softgrasp.envs.physics.bullet.settings import BulletSettings  # noqa: E402
from softgrasp.envs.physics.bullet.stiffness import bullet_damping_n_s_per_m  # noqa: E402
from softgrasp.envs.physics.particles.settings import ParticleSettings  # noqa: E402
from softgrasp.envs.rig.damping_probe import DampingProbeSettings, measure_damping  # noqa: E402
from softgrasp.envs.rig.trial import close_to_touch  # noqa: E402

RETARDATION_TIMES_S = (0.0, 5e-4, 2e-3)
MIN_WINDOW_S = 0.02
OSCILLATION_AMPLITUDE_M = 5e-4
OSCILLATION_CYCLES = 6
OSCILLATION_RUNS = (("particles", 5.0, None), ("bullet", 5.0, 8e-4), ("bullet", 10.0, 8e-4),
                    ("bullet", 5.0, 4e-4))
"""(backend, frequency Hz, step s; None: the backend's own)."""
PRELOAD_N = 3.0
DEFAULT_SETTINGS = {"particles": ParticleSettings, "bullet": BulletSettings}
"""Each backend's settings class: its defaults without opening a backend."""


def cube(tau_s: float) -> ObjectSpec:
    return ObjectSpec("box", (0.04,) * 3, 0.064, youngs_modulus_pa=2e5,
                      retardation_time_s=tau_s, friction=0.6)


def oscillation_fit(name: str, spec: ObjectSpec, freq_hz: float, dt_s: float | None
                    ) -> tuple[np.ndarray, float, float]:
    """(f0, D, c) fitted to the raw palm force of the driven gap, the fit's R² and the
    compression amplitude reached (m)."""
    settings = dataclasses.replace(DEFAULT_SETTINGS[name](), force_filter_tau_s=0.0)
    backend = make_backend(name, settings=settings, **({} if dt_s is None else {"dt_s": dt_s}))
    rest = backend.reset(spec)
    close_to_touch(backend, rest, 0.2)
    backend.squeeze_force(PRELOAD_N, 0.1)
    backend.advance(0.2)
    centre = float(backend.sensors().palm_gap_m[0]) - OSCILLATION_AMPLITUDE_M
    backend.squeeze_gap(centre, 0.01)
    backend.advance(0.1)
    dt, omega = backend.dt_s, 2.0 * math.pi * freq_hz
    rows = []
    for i in range(int(OSCILLATION_CYCLES / freq_hz / dt)):
        t = (i + 1) * dt
        rate = OSCILLATION_AMPLITUDE_M * omega * abs(math.cos(omega * t))
        backend.squeeze_gap(centre - OSCILLATION_AMPLITUDE_M * math.sin(omega * t), rate + 1e-3)
        s = backend.advance(dt)
        rows.append((float(np.ravel(s.time_s)[0]), float(s.palm_gap_m[0]),
                     float(s.squeeze_force_n[0])))
    backend.close()
    t, gap, force = (np.array(c) for c in zip(*rows, strict=True))
    x = gap.mean() - gap
    v = np.gradient(x, t)
    keep = t > t[0] + 1.0 / freq_hz
    regressors = np.column_stack([np.ones(keep.sum()), x[keep], v[keep]])
    coef, *_ = np.linalg.lstsq(regressors, force[keep], rcond=None)
    residual = force[keep] - regressors @ coef
    return coef, 1.0 - residual.var() / force[keep].var(), float(np.ptp(x[keep]) / 2.0)


def oscillate() -> None:
    print("| backend | f (Hz) | dt (ms) | tau (ms) | amplitude (mm) | D fit (N/m) | static D |"
          " c fit (N s/m) | Kelvin tau D | Bullet's own | R² |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, freq, dt in OSCILLATION_RUNS:
        for tau in RETARDATION_TIMES_S:
            spec = cube(tau)
            lat = discretize(spec)
            d = static_stiffness_n_per_m(lat)
            own = bullet_damping_n_s_per_m(lat, BulletSettings().bending_fraction)
            coef, r2, amp = oscillation_fit(name, spec, freq, dt)
            step = "own" if dt is None else f"{1e3 * dt:g}"
            print(f"| {name} | {freq:g} | {step} | {1e3 * tau:g} | {1e3 * amp:.3f} |"
                  f" {coef[1]:,.0f} | {d:,.0f} | {coef[2]:.2f} | {tau * d:.2f} |"
                  f" {own if name == 'bullet' else tau * d:.2f} | {r2:.4f} |")


def window_s(cfg: DampingProbeSettings, speed_m_s: float, lag_s: float) -> float:
    """The constant-speed part of one run that the fit keeps, s (negative: none)."""
    settle = max(cfg.settle_taus * lag_s, cfg.min_settle_s)
    return cfg.compression_m / speed_m_s - cfg.ramp_s - settle


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.add_argument("--oscillate", action="store_true",
                    help="the driven-gap table instead (the module docstring)")
    if ap.parse_args(argv).oscillate:
        oscillate()
        return 0
    default = DampingProbeSettings()
    print("| backend | speeds (mm/s) | windows (ms) | tau (ms) | truth tau D (N s/m) |"
          " estimate (N s/m) | fit | reason |")
    print("|---|---|---|---|---|---|---|---|")
    for name in ("particles", "bullet"):
        lag = DEFAULT_SETTINGS[name]().force_filter_tau_s
        top = default.compression_m / (default.ramp_s + max(default.settle_taus * lag,
                                                           default.min_settle_s) + MIN_WINDOW_S)
        scale = min(1.0, top / max(default.speeds_m_s))
        for speeds in {default.speeds_m_s, tuple(v * scale for v in default.speeds_m_s)}:
            cfg = DampingProbeSettings(speeds_m_s=speeds)
            windows = ", ".join(f"{1e3 * window_s(cfg, v, lag):.0f}" for v in speeds)
            for tau in RETARDATION_TIMES_S:
                spec = cube(tau)
                truth = tau * static_stiffness_n_per_m(discretize(spec))
                res = measure_damping(make_backend(name), spec, damping=cfg)[0]
                print(f"| {name} | {', '.join(f'{1e3 * v:.1f}' for v in speeds)} | {windows} |"
                      f" {1e3 * tau:g} | {truth:.2f} | {res.damping_n_s_per_m:.2f} |"
                      f" {'ok' if res.fit_ok else 'refused'} | {res.reason} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
