"""The GripForce-v0 experiment: build the table, train the SB3 controllers, evaluate every
controller on unseen objects through the same disturbances, write results.json, figures
and report.md.

    python -m softgrasp.experiments.grip.evaluate --config configs/grip_force.yaml --out
    reports/grip_force

Every test episode i is reset with seed ``episode_seed + i`` and object i of the test list,
so all controllers meet the same object and the same disturbances. Figures and the report
are drawn from results.json alone (``experiments/grip/figures.py``).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from softgrasp.agents.grip.controllers import MaxForce, PolicyController, SlipReflex, TableForce
from softgrasp.agents.grip.sb3 import (
    GripResidualEnv,
    GripSB3Settings,
    behaviour_clone,
    make_model,
    make_transform,
    reflex_demonstrations,
)
from softgrasp.agents.learning_table import LearningTable
from softgrasp.envs.grip_force import GripForceEnv
from softgrasp.envs.labels.oracle_labels import label_objects
from softgrasp.envs.model.families import load_family
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv
from softgrasp.envs.util.files import atomic_write_json
from softgrasp.experiments.config import to_dict
from softgrasp.experiments.grip.config import GripEvalConfig, load_grip_config
from softgrasp.experiments.provenance import provenance

TRACE_KEYS = ("command_n", "grip_force_n", "load_n", "min_force_n", "slip_event", "phase")
# Seeds of the training episodes (BC demonstrations, RL) start far from the test's.
_TRAIN_EPISODE_SEED = 10_000_000


def draw_specs(family: str, count: int, seed: int) -> list[ObjectSpec]:
    fam = load_family(family)
    rng = np.random.default_rng(seed)
    return [fam.sample(rng) for _ in range(count)]


def build_table(cfg: GripEvalConfig, specs: list[ObjectSpec], progress: bool) -> LearningTable:
    labels = label_objects(specs, {"backend": cfg.backend}, workers=1,
                           oracle_batch_size=cfg.oracle_batch_size, progress=progress,
                           desc="oracle labels (train)")
    names = SqueezeLiftEnv(backend=cfg.backend).observation_names
    return LearningTable.build(labels, names)


def run_episode(env: GripForceEnv, controller: Any, spec: ObjectSpec, seed: int,
                trace: bool = False) -> dict[str, Any]:
    obs, _ = env.reset(seed=seed, options={"object": spec})
    controller.reset(obs)
    rows: list[dict[str, Any]] = []
    while True:
        obs, _, terminated, truncated, info = env.step(controller.act(obs))
        if trace:
            rows.append({k: info[k] for k in TRACE_KEYS})
        if terminated or truncated:
            break
    m = info["metrics"]
    out = {"outcome": info["outcome"], "grip_over_min": m["grip_over_min"],
           "mean_grip_force_n": m["mean_grip_force_n"],
           "mean_min_force_n": m["mean_min_force_n"], "peak_strain": m["peak_strain"],
           "total_slip_m": m["total_slip_m"], "slip_events": m["slip_events"],
           "steps": m["steps"], "error": info["error"]}
    if trace:
        out["trace"] = rows
    return out


def train_policies(cfg: GripEvalConfig, table: LearningTable, train_specs: list[ObjectSpec],
                   progress: bool) -> tuple[dict[str, Any], dict[str, Any]]:
    """BC clone of the reflex, then each algorithm fine-tuned from its own clone."""
    from stable_baselines3.common.monitor import Monitor

    rl = cfg.rl
    models: dict[str, Any] = {}
    stats: dict[str, Any] = {}
    # One env for every algorithm: its probe memo then probes each training object once.
    env = GripForceEnv(backend=cfg.backend, object_family=train_specs, **cfg.env)
    for algo in tqdm(rl.algorithms, desc="SB3", disable=not progress):
        st = GripSB3Settings(algorithm=algo, total_timesteps=rl.total_timesteps,
                             residual_scale=rl.residual_scale, residual_base=rl.residual_base,
                             residual_form=rl.residual_form, learning_rate=rl.learning_rate,
                             gamma=rl.gamma, bc_episodes=rl.bc_episodes, bc_epochs=rl.bc_epochs,
                             seed=rl.seed)
        transform = make_transform(TableForce(table, env.observation_names, env.max_force_n),
                                   env.observation_names, st, cfg.reflex, env.schedule.dt_s)
        wrapped = GripResidualEnv(env, transform)
        model = make_model(Monitor(wrapped), st)
        t0 = time.perf_counter()
        bc_loss = math.nan
        if st.bc_episodes:
            reflex = SlipReflex(TableForce(table, env.observation_names, env.max_force_n),
                                cfg.reflex, env.schedule.dt_s)
            x, y = reflex_demonstrations(wrapped, reflex, st.bc_episodes, _TRAIN_EPISODE_SEED)
            bc_loss = behaviour_clone(model, x, y, st.bc_epochs, seed=st.seed)
        wrapped.reset(seed=_TRAIN_EPISODE_SEED + st.bc_episodes)
        if st.total_timesteps:
            model.learn(st.total_timesteps)
        models[algo] = (model, st)
        stats[algo] = {"bc_loss": bc_loss, "train_s": time.perf_counter() - t0,
                       "timesteps": st.total_timesteps, "bc_episodes": st.bc_episodes}
    env.close()
    return models, stats


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    outcomes = [r["outcome"] for r in rows]
    ok = [r for r in rows if r["outcome"] == "success"]
    ratios = [r["grip_over_min"] for r in ok if math.isfinite(r["grip_over_min"])]
    n = len(rows)
    return {"episodes": n, "success_rate": outcomes.count("success") / n,
            **{k: outcomes.count(k) for k in ("success", "slipped", "dropped", "crushed",
                                              "diverged")},
            "median_grip_over_min": float(np.median(ratios)) if ratios else math.nan,
            "p90_grip_over_min": float(np.percentile(ratios, 90)) if ratios else math.nan,
            "median_grip_force_n": float(np.median([r["mean_grip_force_n"] for r in ok]))
            if ok else math.nan,
            "median_total_slip_mm": float(np.median([1e3 * r["total_slip_m"] for r in rows])),
            "mean_slip_events": float(np.mean([r["slip_events"] for r in rows]))}


def targets(summary: dict[str, dict[str, Any]], learned: list[str]) -> dict[str, Any]:
    """The issue's targets, checked for the best learned controller (by success, then
    median grip/min)."""
    if not learned:
        return {}
    best = min(learned, key=lambda k: (-summary[k]["success_rate"],
                                       summary[k]["median_grip_over_min"]))
    b, reflex = summary[best], summary["slip_reflex"]
    return {"controller": best, "holds_98": b["success_rate"] >= 0.98,
            "grip_at_most_reflex": b["median_grip_over_min"] <= reflex["median_grip_over_min"],
            "grip_at_most_1_2_min": b["median_grip_over_min"] <= 1.2,
            "crushes_at_most_reflex": b["crushed"] <= reflex["crushed"]}


def run(cfg: GripEvalConfig, out: Path, progress: bool = True) -> dict[str, Any]:
    t_start = time.perf_counter()
    # The commit that runs, taken now: a commit or an edit during the run is not its code.
    prov = provenance()
    train_specs = draw_specs(cfg.train_family, cfg.train_objects, cfg.train_seed)
    test_specs = draw_specs(cfg.test_family, cfg.test_objects, cfg.test_seed)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    table = build_table(cfg, train_specs, progress)
    timings["labels_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    models, train_stats = train_policies(cfg, table, train_specs, progress)
    timings["train_s"] = time.perf_counter() - t0
    env = GripForceEnv(backend=cfg.backend, object_family=test_specs, **cfg.env)
    names, fmax = env.observation_names, env.max_force_n
    controllers: list[Any] = [
        TableForce(table, names, fmax),
        SlipReflex(TableForce(table, names, fmax), cfg.reflex, env.schedule.dt_s),
        MaxForce(),
    ]
    for algo, (model, st) in models.items():
        transform = make_transform(TableForce(table, names, fmax), names, st, cfg.reflex,
                                   env.schedule.dt_s)
        controllers.append(PolicyController(f"sb3_{algo.lower()}", model, transform))
    t0 = time.perf_counter()
    per_object: dict[str, list[dict[str, Any]]] = {c.name: [] for c in controllers}
    for i, spec in enumerate(tqdm(test_specs, desc="test objects", disable=not progress)):
        for c in controllers:
            per_object[c.name].append(run_episode(env, c, spec, cfg.episode_seed + i,
                                                  trace=i == 0))
    timings["evaluate_s"] = time.perf_counter() - t0
    env.close()
    summary = {name: summarize(rows) for name, rows in per_object.items()}
    learned = [c.name for c in controllers if c.name.startswith("sb3_")]
    timings["total_s"] = time.perf_counter() - t_start
    results = {"provenance": prov, "config": to_dict(cfg), "summary": summary,
               "targets": targets(summary, learned), "training": train_stats,
               "timings": timings, "table_entries": len(table),
               "control_dt_s": env.schedule.dt_s,
               "objects": [s.to_dict() for s in test_specs],
               "episodes": {name: [{k: v for k, v in r.items() if k != "trace"} for r in rows]
                            for name, rows in per_object.items()},
               "example_traces": {name: rows[0]["trace"] for name, rows in per_object.items()}}
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "results.json", results)
    from softgrasp.experiments.grip.figures import write_report

    write_report(results, out)
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="grip_force",
                    help="a config file, or a shipped config's name (default grip_force)")
    ap.add_argument("--out", default="reports/grip_force")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    cfg = load_grip_config(args.config, tuple(args.set))
    results = run(cfg, Path(args.out), progress=not args.no_progress)
    print(json.dumps({"summary": results["summary"], "targets": results["targets"]}, indent=1))
    print(f"report: {Path(args.out) / 'report.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
