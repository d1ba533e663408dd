"""What the oracle-label warm start saves the SB3 grasp-force agent (particle backend).

Labels a training set and a held-out test set from one object family, then trains:
warm start only (0 RL trials), warm start + N trials, and no warm start + N trials. Each is
scored on the held-out objects: median excess force F/F* - 1, the share with F >= F*
(every ``--eval-every`` trials during training, from predictions alone), and at the end
the success rate of real grasp trials at the predicted force.

    python benchmarks/bench_sb3_warmstart.py --timesteps 2000 --cache-dir /tmp/labels
"""

from __future__ import annotations

import argparse
import logging
import time
from dataclasses import replace

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from softgrasp.agents.sb3.regressor import SB3Regressor, SB3Settings
from softgrasp.envs.labels.oracle_labels import OracleLabel, feasible, label_objects
from softgrasp.envs.model.families import load_family
from softgrasp.envs.rig.setup import SimulationDiverged
from softgrasp.envs.rig.trial import grasp_trial
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv


def _score(agent: SB3Regressor, labels: list[OracleLabel]) -> dict[str, float]:
    obs = np.stack([lab.observation for lab in labels])
    force_star = np.array([lab.force_n for lab in labels])
    pred = agent.predict_batch(obs)
    return {"median_excess": float(np.median(pred / force_star - 1.0)),
            "above_fstar": float(np.mean(pred >= force_star)), "pred": pred}


def _trial_success(agent: SB3Regressor, labels: list[OracleLabel], env_kwargs: dict) -> float:
    """Real grasp trials at the predicted forces (captures crushing, unlike F >= F*), on the
    rig of an env built from ``env_kwargs`` (one backend for all objects)."""
    pred = agent.predict_batch(np.stack([lab.observation for lab in labels]))
    setup = SqueezeLiftEnv(**env_kwargs).rig_setup
    rig = setup.make_backend()
    try:
        wins = []
        for lab, f in zip(labels, pred, strict=True):
            try:
                wins.append(grasp_trial(rig, lab.spec, float(f), "force",
                                        setup.trial)[0].success)
            except SimulationDiverged:
                wins.append(False)  # as the env scores it: crushed
    finally:
        rig.close()
    return float(np.mean(wins))


class _EvalCallback(BaseCallback):
    """Scores the deterministic policy on the test labels every ``every`` trials."""

    def __init__(self, agent: SB3Regressor, labels: list[OracleLabel], every: int) -> None:
        super().__init__()
        self.agent, self.labels, self.every = agent, labels, every
        self.rows: list[tuple[int, float, float]] = []
        self._next = every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            s = _score(self.agent, self.labels)
            self.rows.append((self.num_timesteps, s["median_excess"], s["above_fstar"]))
            self._next += self.every
        return True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--family", default="train")
    ap.add_argument("--train-labels", type=int, default=200)
    ap.add_argument("--test-labels", type=int, default=50)
    ap.add_argument("--timesteps", type=int, default=2000)
    ap.add_argument("--eval-every", type=int, default=250)
    ap.add_argument("--algorithm", default="td3")
    ap.add_argument("--force-margin", type=float, default=SB3Settings().force_margin)
    ap.add_argument("--force-cost", type=float, default=None,
                    help="the training env's force_cost (labels and scoring do not use it)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cache-dir", default=None)
    ap.add_argument("--configs", nargs="+", default=["warm0", "warmN", "coldN"],
                    help="warm0 (warm start only), warmN, coldN")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)

    env_kwargs = {"backend": "particles", "object_family": args.family}
    family = load_family(args.family)
    rng_train, rng_test = np.random.default_rng(1), np.random.default_rng(2)
    train_specs = [family.sample(rng_train) for _ in range(args.train_labels)]
    test_specs = [family.sample(rng_test) for _ in range(args.test_labels)]
    t0 = time.perf_counter()
    train = feasible(label_objects(train_specs, env_kwargs, workers=args.workers,
                                   cache_dir=args.cache_dir, desc="train labels"))
    test = feasible(label_objects(test_specs, env_kwargs, workers=args.workers,
                                  cache_dir=args.cache_dir, desc="test labels"))
    print(f"labels: {len(train)} train, {len(test)} test feasible"
          f" ({time.perf_counter() - t0:.0f} s)")

    train_kwargs = dict(env_kwargs)
    if args.force_cost is not None:
        train_kwargs["force_cost"] = args.force_cost
    results = []
    for seed in args.seeds:
        base = SB3Settings(algorithm=args.algorithm, seed=seed, total_timesteps=args.timesteps,
                           force_margin=args.force_margin)
        runs = {"warm0": replace(base, total_timesteps=0), "warmN": base,
                "coldN": replace(base, warm_start=False)}
        for name in args.configs:
            settings = runs[name]
            agent = SB3Regressor(settings, train_kwargs)
            cb = _EvalCallback(agent, test, args.eval_every)
            summary = agent.fit(train, progress=False, callback=cb)
            score = _score(agent, test)
            success = _trial_success(agent, test, env_kwargs)
            results.append((seed, name, settings.total_timesteps, score, success, summary,
                            cb.rows))
            print(f"seed {seed} {name}: excess {score['median_excess']:+.3f}"
                  f" F>=F* {score['above_fstar']:.2f} trial success {success:.2f}"
                  f" wall {summary['wall_s']:.0f} s (warm start"
                  f" {summary['warm_start_wall_s']:.0f} s), train success"
                  f" {summary['final_success_rate']:.2f}", flush=True)
            for step, excess, above in cb.rows:
                print(f"    after {step:5d} trials: excess {excess:+.3f} F>=F* {above:.2f}",
                      flush=True)

    print()
    print(f"| seed | config | RL trials | median excess F/F*-1 | F >= F* | trial success |"
          f" train success (last 100) | wall s | warm-start s |  ({args.algorithm},"
          f" {len(train)} train labels, {len(test)} held-out)")
    print("|---|---|---|---|---|---|---|---|---|")
    for seed, name, steps, score, success, summary, _ in results:
        print(f"| {seed} | {name} | {steps} | {score['median_excess']:+.3f} |"
              f" {score['above_fstar']:.2f} | {success:.2f} |"
              f" {summary['final_success_rate']:.2f} | {summary['wall_s']:.0f} |"
              f" {summary['warm_start_wall_s']:.0f} |")
    print(f"force_margin {args.force_margin}, training force_cost {args.force_cost}")


if __name__ == "__main__":
    main()
