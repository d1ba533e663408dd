"""Sweep of the slip reflex's settings on TRAIN-family objects (never the unseen test ones).

    python benchmarks/bench_grip_reflex.py [--config configs/grip_force.yaml] [--objects 16]

The table is the experiment's own (the config's ``train_objects`` oracle labels). The sweep
objects are a second draw of the train family (``--seed``, not the config's
``train_seed``), so the reflex's feed-forward meets objects the table has not labelled, as
on the test; their episodes use seeds from ``SWEEP_EPISODE_SEED`` on, apart from the
test's (``episode_seed``) and the SB3 training's. Every setting meets the same objects and
the same disturbances.

The rule, fixed before the sweep ran: the highest share held, then the least median grip /
min (over the held episodes). The table prints the settings in that order; the first row
is the choice.

``--only R,G,D,F`` (repeatable) runs just those settings (grip_load_ratio, gain, decay_s,
feed_forward_scale) instead of the grid: a check of chosen settings on another draw, e.g.
``--only 1.1,0.5,0.4,1 --objects 32 --seed 400``.

``--confirm SEED:COUNT`` is the sturdier two-draw rule (issue 16c), fixed before it ran: the
settings that held every object of the first draw (``--seed``, ``--objects``) meet a second
train-family draw (seed SEED, COUNT objects, episode seeds again from ``SWEEP_EPISODE_SEED``);
the choice is the setting that held every object of both draws with the least median grip /
min over both draws' episodes pooled (if none held both, the highest pooled share held).

``--grid 16d`` is issue 16d's grid, with the reflex's refractory time and its squeeze switch
(``refractory_s``, ``boost_in_squeeze``; ``--only`` then takes six values, the switch as
1 or 0). Issue 16d ran it by the same two-draw rule on fresh draws:
``--grid 16d --seed 600 --confirm 610:32``.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from softgrasp.agents.grip.controllers import SlipReflex, TableForce  # noqa: E402
from softgrasp.envs.grip_force import GripForceEnv  # noqa: E402
from softgrasp.experiments.grip.config import load_grip_config  # noqa: E402
from softgrasp.experiments.grip.evaluate import build_table, draw_specs, run_episode, summarize  # noqa: E402

SWEEP_EPISODE_SEED = 20_000_000
GRID = {"grip_load_ratio": (1.05, 1.1, 1.2, 1.3, 1.5),
        "gain": (0.25, 0.5, 1.0),
        "decay_s": (0.1, 0.2, 0.4),
        "feed_forward_scale": (0.9, 1.0)}
GRID_16D = {"grip_load_ratio": (1.05, 1.1, 1.2, 1.3, 1.5),
            "gain": (0.5, 1.0),
            "decay_s": (0.1, 0.2, 0.4),
            "feed_forward_scale": (1.0,),
            "refractory_s": (0.0, 0.1),
            "boost_in_squeeze": (True, False)}
GRIDS = {"16c": GRID, "16d": GRID_16D}


def rank_key(summary: dict) -> tuple[float, float]:
    """The rule: highest share held, then least median grip / min."""
    return (-summary["success_rate"], summary["median_grip_over_min"])


def run_settings(env: GripForceEnv, table, cfg, specs: list, points: list[dict],
                 progress: bool, desc: str) -> list[tuple[dict, list[dict]]]:
    """Each setting's episodes on ``specs`` (the same disturbances for every setting)."""
    names, fmax = env.observation_names, env.max_force_n
    out = []
    for point in tqdm(points, desc=desc, disable=not progress):
        settings = replace(cfg.reflex, **point)
        reflex = SlipReflex(TableForce(table, names, fmax), settings, env.schedule.dt_s)
        out.append((point, [run_episode(env, reflex, spec, SWEEP_EPISODE_SEED + i)
                            for i, spec in enumerate(specs)]))
    return out


def parse_only(text: str, keys: list[str]) -> tuple:
    """One ``--only`` setting: floats, the squeeze switch as 1 or 0."""
    values = text.split(",")
    if len(values) != len(keys):
        raise ValueError(f"--only {text!r}: {len(keys)} values needed ({', '.join(keys)})")
    return tuple(bool(int(v)) if k == "boost_in_squeeze" else float(v)
                 for k, v in zip(keys, values, strict=True))


def print_table(rows: list[tuple[dict, dict]], grid: dict) -> None:
    print("\n| rank | " + " | ".join(grid) + " | held | crushed | median grip / min "
          "| p90 grip / min | slip events / episode |")
    print("|---|" + "---|" * (len(grid) + 5))
    for rank, (point, s) in enumerate(rows, 1):
        print(f"| {rank} | " + " | ".join(f"{point[k]:g}" for k in grid)
              + f" | {s['success_rate']:.1%} | {s['crushed']} | {s['median_grip_over_min']:.3f}"
              f" | {s['p90_grip_over_min']:.3f} | {s['mean_slip_events']:.2f} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/grip_force.yaml")
    ap.add_argument("--objects", type=int, default=16)
    ap.add_argument("--seed", type=int, default=300)
    ap.add_argument("--only", action="append", default=[], metavar="R,G,D,F",
                    help="these settings instead of the grid (repeatable)")
    ap.add_argument("--confirm", default="", metavar="SEED:COUNT",
                    help="the two-draw rule: settings that held all of the first draw meet "
                    "this second train-family draw")
    ap.add_argument("--grid", choices=tuple(GRIDS), default="16c")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    keys = list(GRIDS[args.grid])
    cfg = load_grip_config(args.config)
    progress = not args.no_progress
    t0 = time.perf_counter()
    table = build_table(cfg, draw_specs(cfg.train_family, cfg.train_objects, cfg.train_seed),
                        progress)
    specs = draw_specs(cfg.train_family, args.objects, args.seed)
    env = GripForceEnv(backend=cfg.backend, object_family=specs, **cfg.env)
    points = ([parse_only(text, keys) for text in args.only] if args.only
              else list(itertools.product(*GRIDS[args.grid].values())))
    grid = [dict(zip(keys, values, strict=True)) for values in points]
    first = run_settings(env, table, cfg, specs, grid, progress, "reflex settings")
    env.close()
    rows = sorted(((p, summarize(eps)) for p, eps in first), key=lambda r: rank_key(r[1]))
    print(f"{len(grid)} settings x {len(specs)} `{cfg.train_family}` objects (seed "
          f"{args.seed}), table from {cfg.train_objects} labels (seed {cfg.train_seed}); "
          f"{time.perf_counter() - t0:.0f} s")
    print_table(rows, GRIDS[args.grid])
    if not args.confirm:
        print(f"\nchosen: {rows[0][0]}")
        return 0
    seed2, count2 = (int(v) for v in args.confirm.split(":"))
    specs2 = draw_specs(cfg.train_family, count2, seed2)
    held_all = [(p, eps) for p, eps in first if summarize(eps)["success_rate"] == 1.0]
    env = GripForceEnv(backend=cfg.backend, object_family=specs2, **cfg.env)
    second = dict((tuple(p.values()), eps) for p, eps in
                  run_settings(env, table, cfg, specs2, [p for p, _ in held_all], progress,
                               "second draw"))
    env.close()
    pooled = []
    for p, eps in held_all:
        eps2 = second[tuple(p.values())]
        both = summarize(eps2)["success_rate"] == 1.0
        pooled.append((p, summarize(eps2), summarize(eps + eps2), both))
    pooled.sort(key=lambda r: (not r[3], rank_key(r[2])))
    print(f"\n{len(held_all)} settings held all of the first draw; second draw: {count2} "
          f"`{cfg.train_family}` objects (seed {seed2}); {time.perf_counter() - t0:.0f} s")
    print("\n| rank | " + " | ".join(keys) + " | held (2nd draw) | held (both) | crushed "
          "(both) | median grip / min (both) | p90 grip / min (both) |")
    print("|---|" + "---|" * (len(keys) + 5))
    for rank, (p, s2, s, _) in enumerate(pooled, 1):
        print(f"| {rank} | " + " | ".join(f"{p[k]:g}" for k in keys)
              + f" | {s2['success_rate']:.1%} | {s['success_rate']:.1%} | {s['crushed']} "
              f"| {s['median_grip_over_min']:.3f} | {s['p90_grip_over_min']:.3f} |")
    print(f"\nchosen: {pooled[0][0]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
