"""Why the damping probe refuses on PyBullet (docs/bullet_backend.md, 'The damping probe').

    python benchmarks/bench_bullet_damping.py

A 4 cm material cube (E = 200 kPa) at three retardation times, probed on both backends
with the default speeds and with speeds scaled down until every run's constant-speed
window is longer than ``MIN_WINDOW_S`` on Bullet. For each: the fitted windows' lengths
(X / v - ramp - settle, the settle being ``settle_taus`` times the force filter's lag), the
estimate, the Kelvin truth tau D (D the static solve) and the fit's verdict.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from softgrasp.envs.model.lattice import discretize  # noqa: E402
from softgrasp.envs.model.objects import ObjectSpec  # noqa: E402
from softgrasp.envs.model.stiffness import static_stiffness_n_per_m  # noqa: E402
from softgrasp.envs.physics import make_backend  # noqa: E402
from softgrasp.envs.rig.damping_probe import DampingProbeSettings, measure_damping  # noqa: E402

RETARDATION_TIMES_S = (0.0, 5e-4, 2e-3)
MIN_WINDOW_S = 0.02


def window_s(cfg: DampingProbeSettings, speed_m_s: float, lag_s: float) -> float:
    """The constant-speed part of one run that the fit keeps, s (negative: none)."""
    settle = max(cfg.settle_taus * lag_s, cfg.min_settle_s)
    return cfg.compression_m / speed_m_s - cfg.ramp_s - settle


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.parse_args(argv)
    default = DampingProbeSettings()
    print("| backend | speeds (mm/s) | windows (ms) | tau (ms) | truth tau D (N s/m) |"
          " estimate (N s/m) | fit | reason |")
    print("|---|---|---|---|---|---|---|---|")
    for name in ("particles", "bullet"):
        lag = make_backend(name).settings.force_filter_tau_s
        top = default.compression_m / (default.ramp_s + max(default.settle_taus * lag,
                                                           default.min_settle_s) + MIN_WINDOW_S)
        scale = min(1.0, top / max(default.speeds_m_s))
        for speeds in {default.speeds_m_s, tuple(v * scale for v in default.speeds_m_s)}:
            cfg = DampingProbeSettings(speeds_m_s=speeds)
            windows = ", ".join(f"{1e3 * window_s(cfg, v, lag):.0f}" for v in speeds)
            for tau in RETARDATION_TIMES_S:
                spec = ObjectSpec("box", (0.04,) * 3, 0.064, youngs_modulus_pa=2e5,
                                  retardation_time_s=tau, friction=0.6)
                truth = tau * static_stiffness_n_per_m(discretize(spec))
                res = measure_damping(make_backend(name), spec, damping=cfg)[0]
                print(f"| {name} | {', '.join(f'{1e3 * v:.1f}' for v in speeds)} | {windows} |"
                      f" {1e3 * tau:g} | {truth:.2f} | {res.damping_n_s_per_m:.2f} |"
                      f" {'ok' if res.fit_ok else 'refused'} | {res.reason} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
