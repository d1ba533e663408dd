"""The learning table's safety margin, chosen on training labels only (k-fold).

For each run directory (train.py output), the feasible training labels are split into k
folds; a table built on k-1 folds retrieves each held-out label's command, and the table
gives, per margin, the held-out success (retrieved command >= the label's F*, or >= x* in
displacement control) and the median excess over the successes. A track's margin is the
smallest that keeps held-out success at or above ``--target``; no test object is involved.

    .venv/bin/python benchmarks/bench_table_margin.py --run runs/household [--run ...]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from softgrasp.agents.learning_table import LearningTable  # noqa: E402
from softgrasp.envs.labels.oracle_labels import OracleLabel, feasible  # noqa: E402
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv  # noqa: E402
from softgrasp.experiments.config import load_config  # noqa: E402

MARGINS = (0.0, 0.025, 0.05, 0.075, 0.10, 0.15, 0.20)


def held_out_ratios(run: Path, margin: float, folds: int) -> np.ndarray:
    cfg = load_config(run / "config.yaml")
    labels = feasible([OracleLabel.from_dict(d)
                       for d in json.loads((run / "labels.json").read_text())])
    names = SqueezeLiftEnv(**cfg.env_kwargs()).observation_names
    travel = cfg.env.control_mode == "displacement"
    settings = replace(cfg.table, safety_margin=margin)
    out = []
    for fold in np.array_split(np.arange(len(labels)), folds):
        held = set(fold.tolist())
        table = LearningTable.build([lab for i, lab in enumerate(labels) if i not in held],
                                    names, settings)
        for i in fold:
            r = table.retrieve(labels[i].observation)
            out.append(r.palm_travel_m / labels[i].palm_travel_m if travel
                       else r.force_n / labels[i].force_n)
    return np.asarray(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", type=Path, action="append", required=True)
    p.add_argument("--folds", type=int, default=5)
    p.add_argument("--target", type=float, default=0.97, help="held-out success to keep")
    args = p.parse_args(argv)
    print("| run | margin | held-out success | median excess | chosen |")
    print("|---|---|---|---|---|")
    for run in args.run:
        chosen = None
        for m in MARGINS:
            r = held_out_ratios(run, m, args.folds)
            ok = r >= 1.0
            pick = chosen is None and ok.mean() >= args.target
            chosen = m if pick else chosen
            med = f"{np.median(r[ok] - 1):.1%}" if ok.any() else "–"
            print(f"| {run} | {m:.3f} | {ok.mean():.1%} | {med} | {'yes' if pick else ''} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
