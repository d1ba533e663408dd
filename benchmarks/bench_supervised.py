"""The supervised regressor against the learning table, k-fold on one run's training labels.

    python benchmarks/bench_supervised.py --run runs/quick [--folds 5] [--repeats 5]
        [--target force|travel]

Reads the run's labels.json and config.yaml (train.py writes both). The feasible labels are
split into ``--folds`` folds, ``--repeats`` times with different shuffles (seed 0, 1, …);
each fold is predicted by every method fitted on the other folds. All margins are 0, so the
error is the model's own: |log(prediction / truth)|, truth being F* (force) or the palm
travel at F* (travel). Methods: the MLP and ridge regressors of
:mod:`softgrasp.agents.supervised_regressor` (default settings; ridge at its own best penalty), the
learning table with the run's settings (interpolated and nearest), and the constant: the
training median of F*/W (or of the travel) — the weight_ratio baseline. Only training-family
labels are used: nothing is tuned on the unseen family.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from softgrasp.agents.learning_table import LearningTable  # noqa: E402
from softgrasp.agents.supervised_regressor import SupervisedRegressor, SupervisedSettings  # noqa: E402
from softgrasp.envs.labels.oracle_labels import OracleLabel, feasible  # noqa: E402
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv  # noqa: E402
from softgrasp.experiments.config import load_config  # noqa: E402

QUANTILE = 0.9
RIDGE_WEIGHT_DECAY = 1e-4
"""Ridge's own best penalty on these labels (of 1e-4, 1e-2, 1e-1): the MLP's 1e-2 makes
ridge worse, and each model is compared at its best."""


def _methods(cfg, target: str) -> dict:
    mlp = SupervisedSettings(safety_margin=0.0)
    table = replace(cfg.table, safety_margin=0.0)

    def supervised(settings):
        def fit(train, names):
            reg = SupervisedRegressor.fit(train, names, settings, target=target)
            return reg.predict
        return fit

    def table_fit(mode):
        def fit(train, names):
            t = LearningTable.build(train, names, replace(table, mode=mode))
            if target == "force":
                return lambda o: t.retrieve(o).force_n
            return lambda o: t.retrieve(o).palm_travel_m
        return fit

    def constant(train, names):
        w = names.index("weight_n")
        if target == "force":
            ratio = float(np.median([lab.force_n / lab.observation[w] for lab in train]))
            return lambda o: ratio * float(o[w])
        travel = float(np.median([lab.palm_travel_m for lab in train]))
        return lambda _o: travel

    return {"supervised_mlp": supervised(mlp),
            "supervised_ridge": supervised(replace(mlp, model="ridge",
                                                   weight_decay=RIDGE_WEIGHT_DECAY)),
            "table_interpolated": table_fit("interpolate"),
            "table_nearest": table_fit("nearest"),
            "constant": constant}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", type=Path, required=True, help="a train.py run directory")
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--target", choices=("force", "travel"), default="force")
    args = ap.parse_args(argv)
    cfg = load_config(args.run / "config.yaml")
    names = SqueezeLiftEnv(**cfg.env_kwargs()).observation_names
    labels = feasible(OracleLabel.from_dict(d)
                      for d in json.loads((args.run / "labels.json").read_text()))
    truth = np.array([lab.force_n if args.target == "force" else lab.palm_travel_m
                      for lab in labels])
    methods = _methods(cfg, args.target)
    errors: dict[str, list[float]] = {m: [] for m in methods}
    seconds: dict[str, float] = {m: 0.0 for m in methods}
    for rep in range(args.repeats):
        order = np.random.default_rng(rep).permutation(len(labels))
        for fold in np.array_split(order, args.folds):
            held = set(fold.tolist())
            train = [lab for i, lab in enumerate(labels) if i not in held]
            for name, fit in methods.items():
                t0 = time.perf_counter()
                predict = fit(train, names)
                seconds[name] += time.perf_counter() - t0
                errors[name] += [abs(float(np.log(predict(labels[i].observation) / truth[i])))
                                 for i in fold]
    fits = args.repeats * args.folds
    print(f"{len(labels)} feasible labels from {args.run}, target {args.target},"
          f" {args.folds}-fold x {args.repeats} repeats (each label held out {args.repeats}"
          " times)\n")
    print("| method | median abs log error | p90 | max | fit time per fold (s) |")
    print("|---|---|---|---|---|")
    for name, e in errors.items():
        a = np.array(e)
        print(f"| {name} | {np.median(a):.4f} | {np.quantile(a, QUANTILE):.4f} | {a.max():.4f}"
              f" | {seconds[name] / fits:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
