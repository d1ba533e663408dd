"""Choose the learning table's refinement steps on training-family objects only.

    python benchmarks/bench_refinement.py [--train 40] [--stream 60] [--rounds 2]

The table is built from ``--train`` objects of the ``train`` family (seed 0, as
configs/quick.yaml draws them); the stream is ``--stream`` further ``train``-family objects
(seed 1000: disjoint draws). For each (refine_up, refine_down) the table is refined on the
stream for ``--rounds`` passes, every grasp a real trial on the particle backend, and the
pass after the first (objects seen once) and the first pass (prequential) are scored
against each object's oracle F*. No test-family object is used, so the chosen steps can be
scored on the unseen family without having been tuned on it.
"""

from __future__ import annotations

import argparse
import copy
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from softgrasp.agents.learning_table import LearningTable, TableSettings  # noqa: E402
from softgrasp.envs.labels.oracle_labels import feasible, label_objects  # noqa: E402
from softgrasp.envs.model.families import load_family
from softgrasp.envs.rig.oracle import OracleSettings  # noqa: E402
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv  # noqa: E402
from softgrasp.experiments.scoring import recursive_refinement  # noqa: E402

ENV = {"backend": "particles", "object_family": "train", "max_force_n": 10.0}
ORACLE = OracleSettings(start_fraction=0.6, growth=1.3, max_force_n=30.0, tol=0.02)
UPS = (0.02, 0.05, 0.08, 0.15)
DOWNS = (0.0, 0.002, 0.005, 0.01, 0.02)
STREAM_SEED = 1000


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--train", type=int, default=40)
    ap.add_argument("--stream", type=int, default=60)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cache-dir", type=Path, default=Path("runs/oracle_cache"))
    args = ap.parse_args(argv)
    family = load_family("train")
    rng = np.random.default_rng(0)
    train_specs = [family.sample(rng) for _ in range(args.train)]
    rng = np.random.default_rng(STREAM_SEED)
    stream_specs = [family.sample(rng) for _ in range(args.stream)]
    env = SqueezeLiftEnv(**ENV)
    rig, names = env.rig_setup, env.observation_names
    train = label_objects(train_specs, ENV, workers=args.workers, oracle=ORACLE,
                          cache_dir=args.cache_dir, progress=False)
    stream = feasible(label_objects(stream_specs, ENV, workers=args.workers, oracle=ORACLE,
                                    cache_dir=args.cache_dir, progress=False))
    base = LearningTable.build(train, names, TableSettings())
    print(f"table of {len(base)} train-family entries; stream of {len(stream)} feasible"
          f" train-family objects (of {args.stream}); {args.rounds} passes\n")
    print("| refine_up | refine_down | pass 0 success | pass 0 median excess |"
          f" pass {args.rounds - 1} success | pass {args.rounds - 1} median excess |")
    print("|---|---|---|---|---|---|")
    rows = []
    for up in UPS:
        for down in DOWNS:
            table = copy.deepcopy(base)
            table.settings = replace(base.settings, refine_up=up, refine_down=down)
            _, _, curve = recursive_refinement(table, stream, rig, args.rounds - 1,
                                               progress=False)
            first, last = curve[0], curve[-1]
            rows.append((up, down, first, last))
            print(f"| {up} | {down} | {100 * first['success_rate']:.1f}% |"
                  f" {100 * (first['median_excess_force'] or 0):.1f}% |"
                  f" {100 * last['success_rate']:.1f}% |"
                  f" {100 * (last['median_excess_force'] or 0):.1f}% |")
    # Best: highest success on the last pass, then the lowest median excess there; on a
    # tie, the step closest to today's default (a tie says the step does not matter).
    default = TableSettings()
    up, down, _, last = max(rows, key=lambda r: (
        r[3]["success_rate"], -(r[3]["median_excess_force"] or 1e9),
        -abs(r[0] - default.refine_up), -abs(r[1] - default.refine_down)))
    print(f"\nchosen on train-family objects: refine_up={up}, refine_down={down}"
          f" ({100 * last['success_rate']:.1f}% success,"
          f" {100 * (last['median_excess_force'] or 0):.1f}% median excess on the last pass)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
