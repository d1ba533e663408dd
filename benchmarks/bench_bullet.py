"""How fast the PyBullet backend runs: steps per second, a grasp trial, an oracle label.

    python benchmarks/bench_bullet.py [--damping 0.0] [--no-oracle] [--repeats 3]
        [--out results/bench_bullet.txt]

A 4 cm, 0.1 kg cube with k = 500 N/m on 3x3x3, 4x4x4 and 5x5x5 lattices (alpha = 20, 13.3
and 10 mm). For each: the default timestep and its r = dt sqrt(k/m_node); steps per second
resting on the ground and squeezed at 2 N (one 0.3 s stretch each, after 0.3 s to settle);
the wall time of one ``grasp_trial`` at twice the Coulomb force (a success), of one at
``DROP_FORCE_FACTOR`` times it (a drop), and of one ``min_grasp_force`` label (with its
number of trials). The drop and the label run with the trial's early exit off ("full",
every phase to its end: before) and on ("early": after), alternating, ``--repeats``
times each; the table gives medians. Single process; the trial and label columns are
this process's CPU time by default, the steps per second too (``--clock wall`` for wall
time): other load on the
machine inflates wall time most, and before and after alternate so that it hits both. Two sensing
columns: the resting weight reset() reads against m g, and the filtered palm force over
the last 0.1 s of the 2 N squeeze (after the timed stretch) against the command (relative
errors).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.base import GRAVITY_M_S2, step_count
from softgrasp.envs.physics.bullet.backend import BulletBackend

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
# ... and with this one: a drop, which the early exit ends as soon as it is decided.
DROP_FORCE_FACTOR = 0.3


def _steps_per_s(backend: BulletBackend, duration_s: float, clock: Callable[[], float]) -> float:
    steps = step_count(duration_s, backend.dt_s)
    t0 = clock()
    backend.advance(duration_s)
    return steps / (clock() - t0)


CLOCKS = {"process": time.process_time, "wall": time.perf_counter}


def _timed(times: dict[str, list[float]], key: str, clock: Callable[[], float],
           fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """``fn(*args, **kwargs)``, its duration on ``clock`` appended to ``times[key]``."""
    t0 = clock()
    out = fn(*args, **kwargs)
    times.setdefault(key, []).append(clock() - t0)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--damping", type=float, default=0.0, help="spring damping, N s/m")
    parser.add_argument("--no-oracle", action="store_true", help="skip the oracle column")
    parser.add_argument("--repeats", type=int, default=3,
                        help="timed runs of each trial and label, per early-exit setting")
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="process",
                        help="what the trial and label columns time: this process's CPU"
                        " time (default: steadier on a shared machine; Bullet runs on one"
                        " thread) or wall time")
    parser.add_argument("--out", type=Path, default=None, help="also write the table here")
    args = parser.parse_args()

    # Imported late so --help stays quick.
    from softgrasp.envs.rig.oracle import coulomb_force_n, min_grasp_force
    from softgrasp.envs.rig.trial import grasp_trial

    spec = ObjectSpec(
        "box", (SIDE_M,) * 3, MASS_KG, STIFFNESS_N_PER_M, spring_damping_n_s_per_m=args.damping
    )
    header = (
        f"{'lattice':<8} {'nodes':>5} {'dt ms':>6} {'r':>5} {'rest st/s':>9} "
        f"{'squeeze st/s':>12} {'W err':>7} {'F err':>7} {'trial s':>7} {'trial sim s':>11} "
        f"{'drop s full':>11} {'drop s early':>12} {'drop sim s':>10} "
        f"{'label s full':>12} {'label s early':>13} {'trials':>6}"
    )
    rows = [header, "-" * len(header)]
    clock = CLOCKS[args.clock]
    for alpha in ALPHAS_M:
        lat = discretize(spec, alpha_m=alpha)
        with BulletBackend() as backend:
            rest = backend.reset(spec, lat)
            weight_err = rest.ground_force_n[0] / (MASS_KG * GRAVITY_M_S2) - 1.0
            r = backend.dt_s * math.sqrt(lat.spring_stiffness_n_per_m / lat.particle_mass_kg)
            rest_rate = _steps_per_s(backend, TIMED_S, clock)
            backend.open_palms(float(rest.bbox_max_m[0, 0] - rest.bbox_min_m[0, 0]))
            backend.squeeze_force(SQUEEZE_N, RAMP_S)
            backend.advance(SETTLE_S)
            squeeze_rate = _steps_per_s(backend, TIMED_S, clock)
            held = [backend.advance(FORCE_WINDOW_S / 10).palm_force_n.mean() for _ in range(10)]
            force_err = float(np.mean(held)) / SQUEEZE_N - 1.0
            fc = coulomb_force_n(spec.friction, mass_kg=spec.mass_kg)
            times: dict[str, list[float]] = {}
            for _ in range(args.repeats):
                outcome = _timed(times, "trial", clock, grasp_trial, backend, spec,
                                 TRIAL_FORCE_FACTOR * fc, lattice=lat)[0]
                for early in (False, True):
                    drop = _timed(times, f"drop {early}", clock, grasp_trial, backend, spec,
                                  DROP_FORCE_FACTOR * fc, lattice=lat, early_exit=early)[0]
                    if not args.no_oracle:
                        label = _timed(times, f"label {early}", clock,
                                       min_grasp_force, backend, spec,
                                       lattice=lat, early_exit=early)
            med = {k: float(np.median(v)) for k, v in times.items()}
            trials = 0 if args.no_oracle else len(label.trials)
        n = round(2 * SIDE_M / (2 * alpha)) + 1
        rows.append(
            f"{f'{n}x{n}x{n}':<8} {lat.num_particles:>5} {backend.dt_s * 1e3:>6.3f} {r:>5.2f} "
            f"{rest_rate:>9.0f} {squeeze_rate:>12.0f} {weight_err:>+7.2%} {force_err:>+7.2%} "
            f"{med['trial']:>7.2f} {outcome.sim_time_s:>11.2f} "
            f"{med['drop False']:>11.2f} {med['drop True']:>12.2f} {drop.sim_time_s:>10.2f} "
            f"{med.get('label False', math.nan):>12.1f} {med.get('label True', math.nan):>13.1f}"
            f" {trials:>6}"
        )
        assert outcome.success and drop.dropped, (outcome.outcome, drop.outcome)
    rows.append(f"{args.clock} time; trial, drop and label columns: medians of {args.repeats}"
                " runs, s")
    text = "\n".join(rows)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
