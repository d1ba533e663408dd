"""Speed and accuracy of the particle backend: spring updates/s, trials/s, s per oracle label.

    NUMBA_NUM_THREADS=1 python benchmarks/bench_particles.py [--repeats 3] [--stability]
        [--out results/bench_particles.txt]

Everything runs on one core (the kernel is serial; NUMBA_NUM_THREADS is forced to 1 below).
Each throughput figure is the best of ``--repeats`` timed runs after a warm-up, so
a busy machine shows its least-disturbed figure. Tables:

1. the full step (springs, contacts, palms, integration, checks) for 27, 125 and 512
   particles and batch sizes 1..128: spring updates/s (springs x copies x steps / s) and
   steps/s of the whole batch;
2. energy drift of the free undamped 5^3 lattice over 10^4 steps for both integrators;
3. grasp trials/s and seconds per oracle label (``min_grasp_force``, tol 2%) with the
   default ``TrialSettings``, beside PyBullet's trials/s on the same lattice and trial;
4. the cost of one kernel call (``step(1)``) and of dispatching the kernel's arguments as
   named tuples against plain ones (``particle_kernel.plain``);
5. with ``--stability``: the sweep that measured ``MEASURED_STABLE_RATIO`` (squeeze, lift
   and drop at steps beyond the bound until it blows up).

The numbers these tables gave are in docs/measurements.md, 'Physics backends'.
"""

from __future__ import annotations

import os

os.environ["NUMBA_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import softgrasp.envs.physics.particles.settings as particle_settings  # noqa: E402
from softgrasp.envs.model.lattice import discretize  # noqa: E402
from softgrasp.envs.model.objects import ObjectSpec  # noqa: E402
from softgrasp.envs.physics.base import SimulationDiverged  # noqa: E402
from softgrasp.envs.physics.particles import kernel as particle_kernel  # noqa: E402
from softgrasp.envs.physics.particles.backend import ParticleBackend  # noqa: E402
from softgrasp.envs.rig.oracle import min_grasp_force  # noqa: E402
from softgrasp.envs.rig.trial import TrialSettings, grasp_trial  # noqa: E402

CUBE = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, 500.0, friction=0.5)
DAMPED = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, 500.0, 0.05, friction=0.5)
ALPHAS = (0.02, 0.01, 0.04 / 7)  # 27, 125, 512 particles
BATCHES = (1, 8, 32, 64, 128)
# Spring updates per timed run: long enough to time, short enough to repeat.
UPDATES_PER_RUN = 3e7


def _best_rate(fn, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def throughput(repeats: int) -> list[str]:
    rows = [f"{'particles':>9} {'springs':>7} {'mu':>5} {'B':>4} {'M spring upd/s':>14} "
            f"{'steps/s':>9} {'copy-steps/s':>12}"]
    print(rows[0], flush=True)
    for spec in (CUBE, DAMPED):
        for alpha in ALPHAS:
            lat = discretize(spec, alpha_m=alpha)
            for b in BATCHES:
                be = ParticleBackend(batch_size=b)
                be.reset(spec, lat)
                be.squeeze_gap(float(np.ptp(lat.points[:, 0])) * 0.99, 0.2)  # contacts on
                be.step(200)
                n = max(10, int(UPDATES_PER_RUN / (lat.num_springs * b)))
                best = _best_rate(lambda be=be, n=n: be.step(n), repeats)
                rate = lat.num_springs * b * n / best
                rows.append(
                    f"{lat.num_particles:>9d} {lat.num_springs:>7d} "
                    f"{spec.spring_damping_n_s_per_m:>5.2f} {b:>4d} {rate / 1e6:>14.1f} "
                    f"{n / best:>9.0f} {b * n / best:>12.0f}"
                )
                print(rows[-1], flush=True)
    return rows


def energy_drift() -> list[str]:
    rows = [f"{'integrator':>10} {'steps':>6} {'drift':>10} {'max-min / mean':>14}  note"]
    print(rows[0], flush=True)
    lat = discretize(CUBE, alpha_m=0.01)
    for integrator in ("symplectic", "explicit"):
        be = ParticleBackend(integrator=integrator, gravity_m_s2=0.0)
        be.reset(CUBE, lat)
        pos = be.positions_m()[0]
        pos[:, 2] += 0.5
        vel = np.random.default_rng(0).normal(0.0, 0.01, pos.shape)
        be.set_state(pos, vel - vel.mean(axis=0))
        energy, note = [], ""
        try:
            for _ in range(1000):
                be.step(10)
                energy.append(float(be.kinetic_energy_j()[0] + be.spring_energy_j()[0]))
        except SimulationDiverged as exc:
            note = f"diverged after {round(exc.time_s / be.dt_s)} steps: {exc.cause}"
        e = np.array(energy) if energy else np.array([math.nan])
        tenth = max(len(e) // 10, 1)
        drift = (e[-tenth:].mean() - e[:tenth].mean()) / e[:tenth].mean()
        rows.append(f"{integrator:>10} {10 * len(energy):>6d} {drift:>10.2e} "
                    f"{(e.max() - e.min()) / e.mean():>14.3f}  {note}")
        print(rows[-1], flush=True)
    return rows


def _bullet_trial_rate(lat, trial: TrialSettings) -> float:
    """PyBullet grasp trials/s on the same lattice and trial, for the side-by-side column."""
    from softgrasp.envs.physics.bullet.backend import BulletBackend

    be = BulletBackend()
    try:
        t0 = time.perf_counter()
        grasp_trial(be, CUBE, 1.0, "force", trial, lat)
        return 1.0 / (time.perf_counter() - t0)
    finally:
        be.close()


def trials_and_labels(repeats: int) -> list[str]:
    trial = TrialSettings()
    rows = [f"{'particles':>9} {'B':>3} {'dt us':>6} {'trial sim s':>11} {'trials/s':>8} "
            f"{'oracle s':>8} {'trials':>6} {'F* N':>7} {'PyBullet trials/s':>17} "
            f"{'speed-up':>8}"]
    print(rows[0], flush=True)
    for alpha in (None, 0.01):
        lat = discretize(CUBE, alpha_m=alpha)
        bullet_rate = _bullet_trial_rate(lat, trial)
        for b in (1, 8):
            be = ParticleBackend(batch_size=b)
            forces = np.linspace(0.5, 1.5, b)
            out = grasp_trial(be, CUBE, forces, "force", trial, lat)
            wall = _best_rate(
                lambda be=be, f=forces, lat=lat: grasp_trial(be, CUBE, f, "force", trial, lat),
                repeats,
            )
            t0 = time.perf_counter()
            res = min_grasp_force(be, CUBE, tol=0.02, trial=trial, lattice=lat)
            oracle = time.perf_counter() - t0
            rows.append(
                f"{lat.num_particles:>9d} {b:>3d} {be.dt_s * 1e6:>6.1f} {out[0].sim_time_s:>11.2f}"
                f" {b / wall:>8.2f} {oracle:>8.2f} {len(res.trials):>6d} {res.force_n:>7.4f}"
                f" {bullet_rate:>17.2f} {b / wall / bullet_rate:>7.1f}x"
            )
            print(rows[-1], flush=True)
    return rows


def call_overhead(repeats: int) -> list[str]:
    """Microseconds per ``step(1)`` (Python side, dispatch and one step) and per kernel
    dispatch of zero steps with named against plain tuples, 27 particles."""
    rows = [f"{'B':>3} {'step(1) us':>10} {'named us':>9} {'plain us':>9}"]
    print(rows[0], flush=True)
    lat = discretize(CUBE, alpha_m=0.02)
    calls = 5000
    for b in (1, 8):
        be = ParticleBackend(batch_size=b)
        be.reset(CUBE, lat)
        clock = particle_kernel.Clock(t0=be.time_s, dt=be.dt_s, n_steps=0, symplectic=True)
        named = (be._state, be._springs, be._env, be._anchors, be._palms, be._lift,
                 be._sensing, be._limits, clock)
        plain = particle_kernel.plain(*named)
        particle_kernel.run_steps(*named)  # compile the named-tuple signature once

        def per_call(fn) -> float:
            return _best_rate(lambda: [fn() for _ in range(calls)], repeats) / calls * 1e6

        rows.append(f"{b:>3d} {per_call(lambda be=be: be.step(1)):>10.2f} "
                    f"{per_call(lambda a=named: particle_kernel.run_steps(*a)):>9.2f} "
                    f"{per_call(lambda a=plain: particle_kernel.run_steps(*a)):>9.2f}")
        print(rows[-1], flush=True)
    return rows


def stability_sweep() -> list[str]:
    rows = [f"{'particles':>9} {'mu':>5} {'dt/(T0/10)':>10} {'r':>6} {'r undamped':>10}  outcome"]
    print(rows[0], flush=True)
    particle_settings.MEASURED_STABLE_RATIO = 10.0  # let the sweep step past the bound
    for alpha, mu in ((0.02, 0.0), (0.01, 0.0), (0.01, 0.05), (0.04 / 7, 0.0)):
        spec = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, 500.0, mu, friction=0.8)
        lat = discretize(spec, alpha_m=alpha)
        for mult in (1.0, 1.1, 1.2, 1.3, 1.4):
            be = ParticleBackend(batch_size=2)
            be.reset(spec, lat)
            # The T0/10 rule is a property of the lattice: bypass it to probe the contact bound.
            be._dt = lat.max_stable_dt_s() * mult
            be._allocate(lat)
            d = be._derived
            r = math.sqrt(d.omega2 * be.dt_s**2 + 2 * d.gamma * be.dt_s)
            try:
                be.step(300)
                be.open_palms(0.042)
                be.squeeze_force(np.array([1.0, 3.0]), 0.02)
                be.advance(0.05)
                be.lift_to(0.03, 0.05)
                be.advance(0.07)
                be.open_palms(0.08)
                be.advance(0.08)
                outcome = "stable"
            except SimulationDiverged as exc:
                outcome = str(exc)
            rows.append(f"{lat.num_particles:>9d} {mu:>5.2f} {mult:>10.2f} {r:>6.3f} "
                        f"{be.dt_s * math.sqrt(d.omega2):>10.3f}  {outcome}")
            print(rows[-1], flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--stability", action="store_true", help="also run the r sweep")
    parser.add_argument("--out", type=Path, default=None, help="also write the tables here")
    args = parser.parse_args()
    rows = ["# 1. full step, one core"] + throughput(args.repeats)
    rows += ["", "# 2. energy drift, free undamped 5^3 lattice"] + energy_drift()
    rows += ["", "# 3. trials and oracle labels (default TrialSettings)"]
    rows += trials_and_labels(args.repeats)
    rows += ["", "# 4. per-call cost"] + call_overhead(args.repeats)
    if args.stability:
        rows += ["", "# 5. stability sweep"] + stability_sweep()
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
