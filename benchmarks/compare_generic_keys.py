"""The generic track's linear key against its two-slope key, item by item (docs/results.md).

    python benchmarks/compare_generic_keys.py --linear reports/generic --curve reports/generic_curve

Reads both evaluations' ``per_object.csv`` (the same test objects and labels: the configs
differ only in the table's key and the supervised regressor's features) and names each
object's catalogue item by drawing the test catalogue again with the evaluation's seed. Per
item and over all objects it prints, for the table and the supervised regressor under each
key: success, median excess over F*, and the drops, slips and crushes, counting every
requested object (those not scored are counted in their own column).
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from softgrasp.envs.model.families import load_family  # noqa: E402
from softgrasp.experiments.config import load_config  # noqa: E402

METHODS = ("table_interpolated", "supervised")
FAILURES = ("dropped", "slipped", "crushed")


def _rows(report: Path) -> list[dict[str, str]]:
    with open(report / "per_object.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _items(run_config: Path, n: int) -> dict[str, str]:
    """Object hash -> catalogue item, from the evaluation's own draw."""
    cfg = load_config(run_config)
    catalogue = load_family(cfg.evaluate.objects)
    rng = np.random.default_rng(cfg.evaluate.seed)
    pairs = [catalogue.sample_item(rng) for _ in range(n)]
    return {spec.content_hash(): name for name, spec in pairs}


def _cell(rows: list[dict[str, str]], method: str) -> str:
    scored = [r for r in rows if r["scored"] == "True"]
    if not scored:
        return "–"
    won = [r for r in scored if r[f"{method}_outcome"] == "success"]
    excess = [float(r[f"{method}_steady_force_n"]) / float(r["oracle_force_n"]) - 1.0
              for r in won]
    fails = ", ".join(f"{sum(r[f'{method}_outcome'] == o for r in scored)} {o}"
                      for o in FAILURES if any(r[f"{method}_outcome"] == o for r in scored))
    median = f"{100 * float(np.median(excess)):.1f}%" if excess else "–"
    return f"{len(won)}/{len(scored)}, {median}" + (f" ({fails})" if fails else "")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--linear", type=Path, required=True, help="generic.yaml's report folder")
    p.add_argument("--curve", type=Path, required=True, help="generic_curve.yaml's report")
    p.add_argument("--config", type=Path, default=Path("configs/generic.yaml"))
    args = p.parse_args(argv)
    linear, curve = _rows(args.linear), _rows(args.curve)
    if [r["object"] for r in linear] != [r["object"] for r in curve]:
        raise SystemExit("the two reports score different objects: not the same track")
    names = _items(args.config, len(linear))
    groups: dict[str, list[int]] = defaultdict(list)
    for i, r in enumerate(linear):
        groups[names.get(r["object"], "(not drawn)")].append(i)
    print("success / scored, median excess (failures); key: linear = (W, D, extent),"
          " curve = linear + D_s, D_l")
    print("| item | objects | not scored | " + " | ".join(
        f"{m}, {k}" for m in METHODS for k in ("linear", "curve")) + " |")
    print("|---|---|---|" + "---|" * (2 * len(METHODS)))
    for name in [*sorted(groups), "all"]:
        idx = range(len(linear)) if name == "all" else groups[name]
        lin, cur = [linear[i] for i in idx], [curve[i] for i in idx]
        cells = [_cell(rows, m) for m in METHODS for rows in (lin, cur)]
        unscored = sum(r["scored"] != "True" for r in lin)
        print(f"| {name} | {len(lin)} | {unscored} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
