"""Which SB3 variant to ship for GripForce-v0, measured on held-out TRAIN-family objects.

    python benchmarks/bench_grip_rl.py --variant 'NAME:rl.algorithms=[SAC];rl.total_timesteps=5000'

Each ``--variant`` is a name and ``;``-separated ``key=value`` overrides of the config (as
``grip_force_eval --set``). Every variant trains exactly as ``softgrasp.experiments.grip.evaluate``
does (same table, same training objects, same seeds), then each of its policies and the
config's slip reflex meet the same held-out draw of the train family (``--seed``, not the
table's ``train_seed`` nor the reflex sweep's 300 and 400; never the unseen test objects),
with episode seeds from ``HELD_OUT_EPISODE_SEED`` on, apart from the test's, the training's
and the reflex sweep's.

The rule, fixed before it ran (issue 16c): a policy that held every held-out object beats one
that did not; then the least median grip / min; if none held all, the highest share held.
The table prints the policies in that order; the first row is the choice.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import yaml
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from softgrasp.agents.grip.controllers import PolicyController, SlipReflex, TableForce  # noqa: E402
from softgrasp.agents.grip.sb3 import make_transform  # noqa: E402
from softgrasp.envs.grip_force import GripForceEnv  # noqa: E402
from softgrasp.experiments.config import apply_overrides, from_dict, to_dict  # noqa: E402
from softgrasp.experiments.grip.config import GripEvalConfig  # noqa: E402
from softgrasp.experiments.grip.evaluate import (  # noqa: E402
    build_table,
    draw_specs,
    run_episode,
    summarize,
    train_policies,
)

HELD_OUT_EPISODE_SEED = 30_000_000
# What the table and the training pool are made of: every variant must share them.
_SHARED = ("backend", "train_family", "train_objects", "train_seed", "oracle_batch_size")


def rank_key(summary: dict[str, Any]) -> tuple[bool, float, float]:
    """The rule: held every object, then least median grip / min, then highest share held."""
    return (summary["success_rate"] < 1.0, -summary["success_rate"],
            summary["median_grip_over_min"])


def parse_variant(text: str, base: dict[str, Any]) -> tuple[str, GripEvalConfig]:
    name, _, body = text.partition(":")
    overrides = [item for item in body.split(";") if item.strip()]
    return name, from_dict(GripEvalConfig, apply_overrides(json.loads(json.dumps(base)),
                                                           overrides))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/grip_force.yaml")
    ap.add_argument("--variant", action="append", required=True, metavar="NAME:K=V;K=V")
    ap.add_argument("--objects", type=int, default=32)
    ap.add_argument("--seed", type=int, default=500)
    ap.add_argument("--out", default="", help="write the rows here as JSON")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    base = yaml.safe_load(Path(args.config).read_text()) or {}
    variants = [parse_variant(text, base) for text in args.variant]
    first = variants[0][1]
    for name, cfg in variants:
        for key in _SHARED:
            if getattr(cfg, key) != getattr(first, key):
                raise ValueError(f"variant {name!r}: {key} must be the same in every variant")
    progress = not args.no_progress
    t0 = time.perf_counter()
    train_specs = draw_specs(first.train_family, first.train_objects, first.train_seed)
    table = build_table(first, train_specs, progress)
    specs = draw_specs(first.train_family, args.objects, args.seed)
    rows: list[dict[str, Any]] = []
    reflexes_done: set[str] = set()
    for name, cfg in variants:
        models, stats = train_policies(cfg, table, train_specs, progress)
        env = GripForceEnv(backend=cfg.backend, object_family=specs, **cfg.env)
        names, fmax, dt = env.observation_names, env.max_force_n, env.schedule.dt_s
        controllers: list[tuple[str, Any, dict[str, Any]]] = []
        key = json.dumps(to_dict(cfg.reflex), sort_keys=True)
        if key not in reflexes_done:  # the baseline, once per reflex setting
            reflexes_done.add(key)
            controllers.append(("slip_reflex", SlipReflex(TableForce(table, names, fmax),
                                                          cfg.reflex, dt), {}))
        for algo, (model, st) in models.items():
            transform = make_transform(TableForce(table, names, fmax), names, st, cfg.reflex, dt)
            controllers.append((f"{name}/{algo}", PolicyController(algo, model, transform),
                                {"settings": dataclasses.asdict(st), **stats[algo]}))
        for label, c, extra in tqdm(controllers, desc=name, disable=not progress):
            eps = [run_episode(env, c, spec, HELD_OUT_EPISODE_SEED + i)
                   for i, spec in enumerate(specs)]
            rows.append({"controller": label, "summary": summarize(eps), **extra})
        env.close()
    rows.sort(key=lambda r: rank_key(r["summary"]))
    print(f"{len(variants)} variants; held out: {len(specs)} `{first.train_family}` objects "
          f"(seed {args.seed}); table and training pool: {first.train_objects} (seed "
          f"{first.train_seed}); {time.perf_counter() - t0:.0f} s")
    print("\n| rank | controller | held | crushed | median grip / min | p90 grip / min "
          "| slip events / episode | train s |")
    print("|---|---|---|---|---|---|---|---|")
    for rank, r in enumerate(rows, 1):
        s = r["summary"]
        train_s = f"{r['train_s']:.0f}" if "train_s" in r else "-"
        print(f"| {rank} | {r['controller']} | {s['success_rate']:.1%} | {s['crushed']} "
              f"| {s['median_grip_over_min']:.3f} | {s['p90_grip_over_min']:.3f} "
              f"| {s['mean_slip_events']:.2f} | {train_s} |")
    learned = [r for r in rows if r["controller"] != "slip_reflex"]
    if learned:
        print(f"\nchosen: {learned[0]['controller']}")
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
