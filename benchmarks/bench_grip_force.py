"""Control steps per second and episode cost of SoftGrasp/GripForce-v0, per backend and
particle count.

    python benchmarks/bench_grip_force.py [--repeats 5] [--backends particles,bullet]

One process, one core. Each row is one 6 cm cube whose mass sets its particle count (the
lattice's density rule: 0.1 kg → 27 ... 0.8 kg → 216), held with a constant
``HOLD_FACTOR`` x W / (2 mu) through the default schedule (50 Hz, 100 control steps, 2 s
simulated): every episode runs to the end. ``steps/s`` is control steps over the time
spent in ``step`` alone; ``reset s`` is a reset whose probe is memoized (the object seen
before: the rig rebuilt, the palms closed, the disturbances drawn); ``probe s`` the first
reset of the object (v0's probe); ``episode s`` a memoized reset plus the 100 steps.
Medians over ``repeats`` episodes, after one warm-up episode (numba compiles, PyBullet
connects).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from softgrasp.envs.actions import command_to_action
from softgrasp.envs.grip_force import GripForceEnv
from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.base import GRAVITY_M_S2

HOLD_FACTOR = 3.0
MAX_FORCE_N = 50.0
SIZE_M = 0.06
MASSES_KG = {"particles": (0.1, 0.2, 0.4, 0.8), "bullet": (0.1, 0.2)}


def cube(mass_kg: float) -> ObjectSpec:
    return ObjectSpec("box", (SIZE_M,) * 3, mass_kg, 800.0, 0.05, friction=0.6)


def measure(backend: str, spec: ObjectSpec, repeats: int) -> dict[str, float]:
    env = GripForceEnv(backend=backend, object_family=[spec], max_force_n=MAX_FORCE_N)
    hold_n = HOLD_FACTOR * spec.mass_kg * GRAVITY_M_S2 / (2.0 * spec.friction)
    action = np.array([command_to_action(hold_n, MAX_FORCE_N)], dtype=np.float32)
    t0 = time.perf_counter()
    env.reset(seed=0)
    probe_s = time.perf_counter() - t0
    rates, resets, episodes = [], [], []
    for ep in range(repeats + 1):
        t0 = time.perf_counter()
        env.reset(seed=ep + 1)
        reset_s = time.perf_counter() - t0
        steps, stepping = 0, 0.0
        while True:
            t1 = time.perf_counter()
            *_, terminated, truncated, info = env.step(action)
            stepping += time.perf_counter() - t1
            steps += 1
            if terminated or truncated:
                break
        if ep > 0:  # the first is the warm-up
            rates.append(steps / stepping)
            resets.append(reset_s)
            episodes.append(reset_s + stepping)
    env.close()
    return {"steps_per_s": statistics.median(rates), "reset_s": statistics.median(resets),
            "probe_s": probe_s, "episode_s": statistics.median(episodes),
            "outcome": info["outcome"]}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--backends", default="particles,bullet")
    args = p.parse_args()
    print("| backend | particles | steps/s | reset s | probe s | episode s | outcome |")
    print("|---|---|---|---|---|---|---|")
    for backend in args.backends.split(","):
        for mass in MASSES_KG[backend]:
            spec = cube(mass)
            n = discretize(spec).num_particles
            r = measure(backend, spec, args.repeats)
            print(f"| {backend} | {n} | {r['steps_per_s']:.0f} | {r['reset_s']:.3f} |"
                  f" {r['probe_s']:.2f} | {r['episode_s']:.3f} | {r['outcome']} |", flush=True)


if __name__ == "__main__":
    main()
