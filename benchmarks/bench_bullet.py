"""How fast the PyBullet backend runs: steps per second, a grasp trial, an oracle label.

    python benchmarks/bench_bullet.py [--damping 0.0] [--no-oracle] [--out results/bench_bullet.txt]

A 4 cm, 0.1 kg cube with k = 500 N/m on 3x3x3, 4x4x4 and 5x5x5 lattices (alpha = 20, 13.3
and 10 mm). For each: the default timestep and its r = dt sqrt(k/m_node); steps per second
resting on the ground and squeezed at 2 N (one 0.3 s stretch each, after 0.3 s to settle);
the wall time of one ``grasp_trial`` at twice the Coulomb force, and of one
``min_grasp_force`` label (with its number of trials). Single process, wall-clock seconds;
other load on the machine shows up in the numbers. Two sensing columns: the resting weight
reset() reads against m g, and the filtered palm force over the last 0.1 s of the 2 N
squeeze (after the timed stretch) against the command (relative errors).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from envs.lattice import discretize
from envs.objects import ObjectSpec
from envs.physics.base import GRAVITY_M_S2, step_count
from envs.physics.bullet import BulletBackend

SIDE_M = 0.04
MASS_KG = 0.1
STIFFNESS_N_PER_M = 500.0
ALPHAS_M = (0.02, 0.04 / 3.0, 0.01)
SQUEEZE_N = 2.0
RAMP_S = 0.1
SETTLE_S = 0.3
TIMED_S = 0.3
# The steady palm force is the mean of ten readings over this window after the timed one.
FORCE_WINDOW_S = 0.1
# The grasp trial squeezes with this multiple of the rigid Coulomb estimate: a success.
TRIAL_FORCE_FACTOR = 2.0


def _steps_per_s(backend: BulletBackend, duration_s: float) -> float:
    steps = step_count(duration_s, backend.dt_s)
    t0 = time.perf_counter()
    backend.advance(duration_s)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--damping", type=float, default=0.0, help="spring damping, N s/m")
    parser.add_argument("--no-oracle", action="store_true", help="skip the oracle column")
    parser.add_argument("--out", type=Path, default=None, help="also write the table here")
    args = parser.parse_args()

    # Imported late so --help stays quick.
    from envs.oracle import coulomb_force_n, min_grasp_force
    from envs.trial import grasp_trial

    spec = ObjectSpec(
        "box", (SIDE_M,) * 3, MASS_KG, STIFFNESS_N_PER_M, spring_damping_n_s_per_m=args.damping
    )
    header = (
        f"{'lattice':<8} {'nodes':>5} {'dt ms':>6} {'r':>5} {'rest st/s':>9} "
        f"{'squeeze st/s':>12} {'W err':>7} {'F err':>7} {'trial s':>7} {'trial sim s':>11} "
        f"{'oracle s':>8} {'trials':>6}"
    )
    rows = [header, "-" * len(header)]
    for alpha in ALPHAS_M:
        lat = discretize(spec, alpha_m=alpha)
        with BulletBackend() as backend:
            rest = backend.reset(spec, lat)
            weight_err = rest.ground_force_n[0] / (MASS_KG * GRAVITY_M_S2) - 1.0
            r = backend.dt_s * math.sqrt(lat.spring_stiffness_n_per_m / lat.particle_mass_kg)
            rest_rate = _steps_per_s(backend, TIMED_S)
            backend.open_palms(float(rest.bbox_max_m[0, 0] - rest.bbox_min_m[0, 0]))
            backend.squeeze_force(SQUEEZE_N, RAMP_S)
            backend.advance(SETTLE_S)
            squeeze_rate = _steps_per_s(backend, TIMED_S)
            held = [backend.advance(FORCE_WINDOW_S / 10).palm_force_n.mean() for _ in range(10)]
            force_err = float(np.mean(held)) / SQUEEZE_N - 1.0
            force = TRIAL_FORCE_FACTOR * coulomb_force_n(spec.friction, mass_kg=spec.mass_kg)
            t0 = time.perf_counter()
            outcome = grasp_trial(backend, spec, force, lattice=lat)[0]
            trial_s = time.perf_counter() - t0
            oracle_s, trials = math.nan, 0
            if not args.no_oracle:
                t0 = time.perf_counter()
                label = min_grasp_force(backend, spec, lattice=lat)
                oracle_s, trials = time.perf_counter() - t0, len(label.trials)
        n = round(2 * SIDE_M / (2 * alpha)) + 1
        rows.append(
            f"{f'{n}x{n}x{n}':<8} {lat.num_particles:>5} {backend.dt_s * 1e3:>6.3f} {r:>5.2f} "
            f"{rest_rate:>9.0f} {squeeze_rate:>12.0f} {weight_err:>+7.2%} {force_err:>+7.2%} "
            f"{trial_s:>7.2f} "
            f"{outcome.sim_time_s:>11.2f} {oracle_s:>8.1f} {trials:>6}"
        )
    text = "\n".join(rows)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
