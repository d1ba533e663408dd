"""Oracle labels per second on the local pool and on Ray, and Ray's per-task overhead.

    python benchmarks/bench_ray.py [--config configs/quick.yaml] [--labels 12] [--repeats 3]
                                   [--noop-tasks 1000]

Needs the [ray] extra (but for ``--sb3``); without it the benchmark says so in one line and
measures nothing. Labels: ``--labels`` objects of the config's training family (seed
0), labelled with no cache (every label computed) by ``label_objects`` on 1 and 2 workers:
the local executor (one worker: in this process; two: the spawn pool, its start included,
as a user pays it) against a local Ray instance of as many CPUs (``ray.init`` timed apart;
its workers' start is in the first run), run after run in turn so that both see the same
load from other jobs.
All side by side in one run: the first run of each (the local pool spawns its workers,
which compile numba's kernels, on every map; Ray's workers start once and serve every later
map) and the median of the later runs. Overhead: ``--noop-tasks`` tasks that
do nothing, one job per task (Ray's cost per task), and the same jobs batched as
``map_jobs`` batches them; the local pool's per-job cost for comparison. The closing lines
say from which job length and cluster size Ray pays.

``--sb3`` instead measures what Ray-actor rollouts could gain: the config's SB3 agent trained
with ``n_envs=1`` (all in this process, so each part can be timed) on ``--sb3-labels``
objects' labels for ``--sb3-trials`` RL trials, its time split into env work (probes and
trials) and gradient steps.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.optional_extras import missing_extra  # noqa: E402
from softgrasp.envs.labels.executors import ExecutorSettings  # noqa: E402
from softgrasp.envs.labels.oracle_labels import label_objects  # noqa: E402
from softgrasp.envs.labels.parallel import map_jobs  # noqa: E402
from softgrasp.envs.model.families import load_family
from softgrasp.experiments.config import load_config  # noqa: E402

WORKERS = (1, 2)
RAY = ExecutorSettings("ray", "local")


def noop(job: int) -> int:
    return job


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def per_job_overhead(n: int, repeats: int, cpus: int) -> dict[str, float]:
    """Seconds per no-op job: Ray one job per task, Ray batched, the local pool."""
    jobs = list(range(n))
    import ray

    ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False)
    map_jobs(noop, jobs[:2 * cpus], progress=False, executor=RAY, jobs_per_task=1)  # warm
    out = {
        "ray, 1 job per task": statistics.median(
            _timed(lambda: map_jobs(noop, jobs, progress=False, executor=RAY, jobs_per_task=1))
            for _ in range(repeats)) / n,
        "ray, batched (auto)": statistics.median(
            _timed(lambda: map_jobs(noop, jobs, progress=False, executor=RAY))
            for _ in range(repeats)) / n,
    }
    ray.shutdown()
    out["local pool (its start included)"] = statistics.median(
        _timed(lambda: map_jobs(noop, jobs, workers=cpus, progress=False))
        for _ in range(repeats)) / n
    return out


def sb3_time_split(cfg, specs, trials: int) -> None:
    """Print where ``SB3Regressor.fit``'s time goes: env work against gradient steps."""
    from collections import Counter
    from dataclasses import replace

    import softgrasp.agents.sb3.warm_start as warm
    from softgrasp.agents.sb3.regressor import SB3Regressor
    from softgrasp.envs.labels.oracle_labels import feasible
    from softgrasp.envs.squeeze_lift import SqueezeLiftEnv

    spent: Counter[str] = Counter()

    def timed(owner, name: str, key: str) -> None:
        inner = getattr(owner, name)

        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return inner(*a, **k)
            finally:
                spent[key] += time.perf_counter() - t0
        setattr(owner, name, wrapper)

    labels = feasible(label_objects(specs, cfg.env_kwargs(), workers=max(WORKERS),
                                    oracle_batch_size=cfg.oracle.batch_size,
                                    oracle=cfg.oracle.settings, progress=False))
    for owner, name, key in [
            (SqueezeLiftEnv, "reset", "RL: env resets (a new object, probed)"),
            (SqueezeLiftEnv, "step", "RL: env steps (the grasp trials)"),
            (warm, "prefill_transitions", "warm start: replay pre-fill (trials)"),
            (warm, "pretrain_critic", "warm start: critic fit (gradient)"),
            (warm.TD3BC, "train", "RL: gradient steps"),
            (warm, "pretrain_actor", "warm start: actor regression (gradient)")]:
        timed(owner, name, key)
    agent = SB3Regressor(replace(cfg.sb3_settings(), n_envs=1, total_timesteps=trials),
                         cfg.env_kwargs())
    total = _timed(lambda: agent.fit(labels, log_dir=None, progress=False))
    print(f"SB3 fit on {len(labels)} labels, {trials} RL trials, n_envs=1: {total:.1f} s\n")
    print("| part | s | share |\n|---|---|---|")
    for key, seconds in [*spent.most_common(), ("other", total - sum(spent.values()))]:
        print(f"| {key} | {seconds:.1f} | {seconds / total:.0%} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=Path("configs/quick.yaml"))
    ap.add_argument("--labels", type=int, default=12)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--noop-tasks", type=int, default=1000)
    ap.add_argument("--sb3", action="store_true", help="measure SB3's time split instead")
    ap.add_argument("--sb3-labels", type=int, default=24)
    ap.add_argument("--sb3-trials", type=int, default=300)
    args = ap.parse_args(argv)
    why = None if args.sb3 else missing_extra("ray", "ray", "bench_ray.py but for --sb3")
    if why:
        print(why, file=sys.stderr)
        return 1
    cfg = load_config(args.config)
    env_kwargs = cfg.env_kwargs()
    family = load_family(cfg.env.object_family)
    rng = np.random.default_rng(0)
    if args.sb3:
        sb3_time_split(cfg, [family.sample(rng) for _ in range(args.sb3_labels)],
                       args.sb3_trials)
        return 0
    specs = [family.sample(rng) for _ in range(args.labels)]

    def label(workers: int, executor: ExecutorSettings) -> None:
        label_objects(specs, env_kwargs, workers=workers, oracle_batch_size=cfg.oracle.batch_size,
                      oracle=cfg.oracle.settings, cache_dir=None, progress=False,
                      executor=executor)

    import ray

    rows = []
    for workers in WORKERS:
        start = _timed(lambda w=workers: ray.init(num_cpus=w, include_dashboard=False,
                                                   log_to_driver=False))
        local, on_ray = [], []
        for _ in range(args.repeats):  # interleaved: both see the same load from others
            local.append(_timed(lambda w=workers: label(w, ExecutorSettings())))
            on_ray.append(_timed(lambda w=workers: label(w, RAY)))
        ray.shutdown()
        rows.append((workers, "local (in process)" if workers == 1 else "local pool", 0.0,
                     local))
        rows.append((workers, "ray", start, on_ray))
    overhead = per_job_overhead(args.noop_tasks, args.repeats, max(WORKERS))

    print(f"{args.labels} oracle labels of {cfg.env.object_family!r} ({cfg.env.backend},"
          f" {args.config}), no cache; {args.repeats} runs each\n")
    print("| workers | executor | start s | 1st run s | later runs s (median) |"
          " labels/s (later) |")
    print("|---|---|---|---|---|---|")
    later: dict[tuple[int, str], float] = {}
    for workers, name, start, walls in rows:
        later[workers, name] = statistics.median(walls[1:] or walls)
        print(f"| {workers} | {name} | {start:.1f} | {walls[0]:.2f} |"
              f" {later[workers, name]:.2f} | {args.labels / later[workers, name]:.2f} |")
    print(f"\n| overhead per job ({args.noop_tasks} no-op jobs, {max(WORKERS)} CPUs) | ms |")
    print("|---|---|")
    for name, seconds in overhead.items():
        print(f"| {name} | {seconds * 1e3:.3f} |")
    c = max(WORKERS)
    start_s = next(start for w, name, start, _ in rows if name == "ray" and w == c)
    t_job = later[1, "local (in process)"] / args.labels  # one label, compiled, one CPU
    task_s = overhead["ray, 1 job per task"]
    print(f"\nOne label takes {t_job:.2f} s on one CPU; Ray's cost per task is"
          f" {task_s / t_job:.3%} of it (1% of a {task_s * 100 * 1e3:.0f} ms job: batch"
          f" shorter ones). On this machine Ray can only match the pool (same {c} cores) and"
          f" costs {start_s:.1f} s to start. On C cluster CPUs against this machine's {c},"
          f" Ray is faster from N > start / (t/{c} - (t + task)/C) labels:")
    for cpus in (4, 16, 64):
        print(f"  C = {cpus}: N > {start_s / (t_job / c - (t_job + task_s) / cpus):.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
