"""Episodes per second of SoftGrasp/SqueezeLift-v0, per backend, with 1 and 2 workers.

    python benchmarks/bench_env.py [--episodes 20] [--backends particles,bullet]

One episode is reset (the probe) + one grasp step. Workers run in an AsyncVectorEnv; the
1-worker row is a plain env in this process. Each figure is measured in this one run, after
one warm-up episode per worker (numba compiles, PyBullet connects).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import softgrasp.envs


def plain_rate(backend: str, episodes: int) -> float:
    env = gym.make(softgrasp.envs.ENV_ID, backend=backend)
    env.reset(seed=0)
    env.step(np.zeros(1, dtype=np.float32))
    t0 = time.perf_counter()
    for i in range(episodes):
        env.reset(seed=i + 1)
        env.step(np.zeros(1, dtype=np.float32))
    env.close()
    return episodes / (time.perf_counter() - t0)


def vector_rate(backend: str, episodes: int, workers: int) -> float:
    vec = gym.make_vec(softgrasp.envs.ENV_ID, num_envs=workers, vectorization_mode="async",
                       backend=backend)
    vec.reset(seed=0)
    action = np.zeros((workers, 1), dtype=np.float32)
    vec.step(action)  # warm-up: every worker has compiled and connected
    t0 = time.perf_counter()
    done = 0
    while done < episodes:
        _, _, term, trunc, _ = vec.step(action)
        done += int(np.sum(term | trunc))
    vec.close()
    return done / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--backends", default="particles,bullet")
    args = p.parse_args()
    print(f"{'backend':<10} {'workers':>7} {'episodes/s':>11} {'s/episode':>10}")
    for backend in args.backends.split(","):
        for workers in (1, 2):
            rate = (plain_rate(backend, args.episodes) if workers == 1
                    else vector_rate(backend, args.episodes, workers))
            print(f"{backend:<10} {workers:>7d} {rate:>11.2f} {1 / rate:>10.3f}", flush=True)


if __name__ == "__main__":
    main()
