"""SB3 training wall time with its envs in the driver, in worker processes and in Ray actors.

    python benchmarks/bench_sb3_workers.py [--config configs/quick.yaml] [--labels 24]
                                           [--trials 160]

The config's SB3 agent, warm-started on ``--labels`` training objects' oracle labels (seed
0, labelled once at the start), then ``--trials`` RL trials, once per layout of its training
envs (``SB3Settings.n_envs`` and ``envs_per_worker``, and the executor). Each row gives the
whole fit's wall time, the RL part's (the warm start runs in the driver in every layout), RL
trials per second and their ratio to one env's, and whether the trained policy predicts
exactly what the local run of the same ``n_envs`` predicts. Layouts of 8 workers run on a
local Ray instance told 8 CPUs: on a machine with fewer cores they are oversubscribed, and
the row says how many cores there were. Ray starts its workers at niceness 15, so that they
yield to the raylet and to every other process: run this on an otherwise idle machine, or the
Ray rows measure the other work. Needs the [ray] extra for the Ray rows (skipped
without it, in one line).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.optional_extras import missing_extra  # noqa: E402
from softgrasp.agents.sb3.regressor import SB3Regressor  # noqa: E402
from softgrasp.envs.labels.executors import LOCAL, ExecutorSettings  # noqa: E402
from softgrasp.envs.labels.oracle_labels import feasible, label_objects  # noqa: E402
from softgrasp.envs.model.families import load_family  # noqa: E402
from softgrasp.experiments.config import load_config  # noqa: E402

RAY = ExecutorSettings("ray", "local")
# (name, n_envs, envs_per_worker, executor); the first is the reference of the ratios.
LAYOUTS = [
    ("1 env, in the driver", 1, 1, LOCAL),
    ("2 envs, SubprocVecEnv (2 processes)", 2, 1, LOCAL),
    ("2 envs, 2 Ray actors", 2, 1, RAY),
    ("8 envs, SubprocVecEnv (8 processes)", 8, 1, LOCAL),
    ("8 envs, 2 processes x 4 in lockstep", 8, 4, LOCAL),
    ("8 envs, 2 Ray actors x 4 in lockstep", 8, 4, RAY),
    ("8 envs, 8 Ray actors", 8, 1, RAY),
]
RAY_CPUS = 8
"""Logical CPUs of the local Ray instance: enough for the 8-actor layout."""


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=Path("configs/quick.yaml"))
    ap.add_argument("--labels", type=int, default=24)
    ap.add_argument("--trials", type=int, default=160)
    args = ap.parse_args(argv)
    no_ray = missing_extra("ray", "ray", "the Ray rows of bench_sb3_workers.py")
    if no_ray is not None:
        print(no_ray, file=sys.stderr)  # first, before minutes of measurement
    cfg = load_config(args.config)
    family = load_family(cfg.env.object_family)
    rng = np.random.default_rng(0)
    specs = [family.sample(rng) for _ in range(args.labels)]
    labels = feasible(label_objects(specs, cfg.env_kwargs(), workers=2,
                                    oracle_batch_size=cfg.oracle.batch_size,
                                    oracle=cfg.oracle.settings, progress=False))
    observations = np.stack([lab.observation for lab in labels])
    if no_ray is None:
        import ray

        ray.init(num_cpus=RAY_CPUS, include_dashboard=False, log_to_driver=False)
    algorithm = cfg.sb3_settings().algorithm
    print(f"SB3 ({algorithm}) of {args.config}: warm start on {len(labels)} labels,"
          f" then {args.trials} RL trials; {_cores()} cores here, Ray told {RAY_CPUS}\n")
    print("| layout | fit (s) | RL (s) | RL trials/s | vs 1 env | same policy as the local"
          " run |\n|---|---|---|---|---|---|")
    base_rate = None
    local_predictions: dict[int, np.ndarray] = {}
    for name, n_envs, per_worker, executor in LAYOUTS:
        if executor.kind == "ray" and no_ray is not None:
            continue
        settings = replace(cfg.sb3_settings(), n_envs=n_envs, envs_per_worker=per_worker,
                           total_timesteps=args.trials)
        agent = SB3Regressor(settings, cfg.env_kwargs())
        t0 = time.perf_counter()
        summary = agent.fit(labels, progress=False, executor=executor)
        wall = time.perf_counter() - t0
        rate = summary["rl_timesteps"] / summary["rl_wall_s"]
        base_rate = base_rate or rate
        predictions = agent.predict_batch(observations)
        same = "reference" if n_envs not in local_predictions else (
            "yes" if np.array_equal(predictions, local_predictions[n_envs]) else "NO")
        local_predictions.setdefault(n_envs, predictions)
        print(f"| {name} | {wall:.1f} | {summary['rl_wall_s']:.1f} | {rate:.2f} |"
              f" {rate / base_rate:.2f}x | {same} |", flush=True)
    if no_ray is None:
        ray.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
