"""The accuracy budget of the fast schedule, lever by lever (docs/fast_schedule.md).

    python benchmarks/bench_accuracy_budget.py [--per-family 7] [--workers 2] [--json PATH]

Reads the golden set (``softgrasp.envs.accuracy_budget.golden_set``: ``--per-family`` draws
from each shipped family) under the reference (the exact schedule at a quarter of its
step), the exact schedule, each lever of the fast schedule alone and all of them, and
prints one row per schedule: the probes' steps and the wall time against the exact
schedule's (sums over the set, both read in this run), and each reading's errors against
the reference (median, p90, max, objects over budget).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from softgrasp.envs import accuracy_budget as budget
from softgrasp.envs.schedule import LEVERS


def _row(name: str, cmp: dict, exact: dict) -> str:
    rows, s = cmp["objects"], cmp["summary"]
    steps = sum(r["steps"] for r in rows) / max(sum(r["steps"] for r in exact["objects"]), 1)
    wall = sum(r["wall_s"] for r in rows) / sum(r["wall_s"] for r in exact["objects"])

    def tails(key: str) -> str:
        t = s[key]
        return f"{t['median']:.2%} / {t['p90']:.2%} / {t['max']:.2%} / {t['over']}"

    o = s["outcomes"]
    return (f"| {name} | {steps:.2f} | {wall:.2f} | {tails('f_star')} | {tails('deformability')}"
            f" | {tails('damping')} | {o['same']}/{o['trials']} | {s['errors']} |"
            f" {'met' if s['ok'] else 'missed'} |")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--per-family", type=int, default=7)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", type=Path, default=None, help="write every reading here")
    args = parser.parse_args(argv)
    objects = budget.golden_set(args.per_family)
    runs = [("reference", "exact", budget.REFERENCE_DT_FRACTION, None),
            ("exact", "exact", 1.0, None)]
    runs += [(f"fast, {lever} only", "fast", 1.0, (lever,)) for lever in LEVERS]
    runs += [("fast", "fast", 1.0, None)]
    readings, wall = {}, {}
    for name, schedule, fraction, levers in runs:
        t0 = time.perf_counter()
        readings[name] = budget.read_all(objects, schedule, fraction, args.workers, levers)
        wall[name] = time.perf_counter() - t0
    ref = readings["reference"]
    cmps = {name: budget.compare(r, ref) for name, r in readings.items() if name != "reference"}
    print(f"{len(objects)} objects ({args.per_family} from each of"
          f" {', '.join(budget.GOLDEN_FAMILIES)}); budget: F* and D within"
          f" {budget.BUDGET['f_star']:.0%}, damping within {budget.BUDGET['damping']:.0%},"
          f" outcomes the same on {budget.OUTCOME_AGREEMENT:.0%} of trials.")
    print("Errors against the reference: median / p90 / max / objects over budget.\n")
    print("| schedule | probe steps vs exact | wall vs exact | F* | D | damping | same outcome"
          " | errors | budget |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, cmp in cmps.items():
        print(_row(name, cmp, cmps["exact"]))
    print("\nWall per run (s): " + ", ".join(f"{k} {v:.0f}" for k, v in wall.items()))
    if args.json is not None:
        args.json.write_text(json.dumps({
            "objects": len(objects), "wall_s": wall,
            "readings": {k: budget.as_dicts(v) for k, v in readings.items()},
            "comparisons": cmps}, indent=1, default=str))


if __name__ == "__main__":
    main()
