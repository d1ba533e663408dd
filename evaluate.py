"""Evaluate a training run on unseen objects: table against policy against the oracle.

    python evaluate.py --run runs/NAME [--objects configs/objects/unseen.yaml | PATH]
                       [--n-objects N] [--seed S] [--workers N] --out reports/NAME

Read top to bottom: the run's settings and learners → test objects → their probe
observations and oracle forces F* → each method's command → a real grasp trial with it →
scores → results.json, per_object.csv, report.md with plots, and a summary on the terminal.
"""

from __future__ import annotations

import argparse
import copy
import csv
import io
import logging
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from agents.learning_table import LearningTable
from envs.files import atomic_write_json, atomic_write_text
from envs.objects import ObjectFamily, load_objects_file
from envs.oracle_labels import feasible, label_objects
from envs.squeeze_lift import SqueezeLiftEnv
from evaluation.config import load_config
from evaluation.report import print_summary, write_report
from evaluation.scoring import (
    METHODS,
    TrialJob,
    coulomb_command_n,
    decide,
    recursive_refinement,
    run_trials,
    score,
)

LOG = logging.getLogger("softgrasp.evaluate")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", type=Path, required=True, help="a run directory from train.py")
    p.add_argument("--objects", default=None,
                   help="family name or YAML (family or 'objects:' list); default: the run's")
    p.add_argument("--n-objects", type=int, default=None, help="objects drawn from a family")
    p.add_argument("--seed", type=int, default=None, help="seed of the drawn objects")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, required=True, help="report directory")
    p.add_argument("--cache-dir", type=Path, default=None,
                   help="oracle label cache (default: the run's ../oracle_cache)")
    p.add_argument("--no-progress", action="store_true")
    return p.parse_args(argv)


def test_objects(source: str, n: int, seed: int) -> list:
    """Specs from an objects file (``objects:`` list) or drawn from a family."""
    path = Path(source)
    if path.suffix in (".yaml", ".yml") and path.is_file():
        data = yaml.safe_load(path.read_text())
        if isinstance(data, dict) and "objects" in data:
            return load_objects_file(path)
    family = ObjectFamily.load(source)
    rng = np.random.default_rng(seed)
    return [family.sample(rng) for _ in range(n)]


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    progress = not args.no_progress
    t_start = time.perf_counter()

    # -- the run: its settings and learners ------------------------------------------------
    if not (args.run / "config.yaml").is_file():
        raise SystemExit(f"{args.run} holds no config.yaml: is it a train.py run directory?")
    cfg = load_config(args.run / "config.yaml")
    env_kwargs = cfg.env_kwargs()
    rig = SqueezeLiftEnv(**env_kwargs).rig_setup
    max_force = cfg.env.max_force_n
    table = LearningTable.load(args.run / "learning_table.json")
    sb3 = None
    if (args.run / "sb3_model.zip").is_file():
        from agents.sb3_regressor import SB3Regressor

        sb3 = SB3Regressor.load(args.run)

    # -- test objects, their probe and oracle F* -------------------------------------------
    source = args.objects or cfg.evaluate.objects
    specs = test_objects(source, args.n_objects or cfg.evaluate.n_objects,
                         cfg.evaluate.seed if args.seed is None else args.seed)
    cache = args.cache_dir or args.run.parent / "oracle_cache"
    labels = label_objects(specs, env_kwargs, workers=args.workers,
                           oracle_batch_size=cfg.oracle.batch_size, oracle=cfg.oracle.settings,
                           cache_dir=cache, progress=progress, desc="test objects: oracle F*")
    labels = feasible(labels)
    if not labels:
        raise SystemExit("no test object could be lifted by any force: nothing to score")
    oracle = [lab.force_n for lab in labels]

    # -- each method's command from the probe observation ------------------------------------
    nearest = copy.deepcopy(table)
    nearest.settings = replace(table.settings, mode="nearest")
    interpolated = copy.deepcopy(table)
    interpolated.settings = replace(table.settings, mode="interpolate")
    weight_idx = table.observation_names.index("weight_n")
    deciders = {
        "table_nearest": lambda o: nearest.retrieve(o).force_n,
        "table_interpolated": lambda o: interpolated.retrieve(o).force_n,
        "coulomb_baseline": lambda o: coulomb_command_n(float(o[weight_idx]), cfg.trial,
                                                        cfg.evaluate.nominal_friction),
        "max_force": lambda o: max_force,
    }
    if sb3 is not None:
        deciders["sb3"] = sb3.predict
    commands, times = {}, {}
    for name, method in deciders.items():
        cmds, dt = decide(method, labels)
        commands[name] = [float(np.clip(c, 0.0, max_force)) for c in cmds]
        times[name] = dt
    outside = [table.retrieve(lab.observation).outside_hull for lab in labels]

    # -- a real grasp trial with every command (one batched pass per object) ----------------
    names = list(deciders)
    jobs = [TrialJob(lab.spec, tuple(commands[m][i] for m in names), rig)
            for i, lab in enumerate(labels)]
    trials = run_trials(jobs, workers=args.workers, progress=progress)
    outcomes = {m: [trials[i][j] for i in range(len(labels))] for j, m in enumerate(names)}

    # -- the table refined recursively on the test stream ---------------------------------------
    recursive = copy.deepcopy(table)
    rec_out, rec_times, curve = recursive_refinement(recursive, labels, rig,
                                                     cfg.evaluate.refine_rounds, progress)
    outcomes["table_recursive"], times["table_recursive"] = rec_out, rec_times
    commands["table_recursive"] = [o.command for o in rec_out]

    # -- scores and the probe's D error -----------------------------------------------------
    methods = {m: score(outcomes[m], oracle, times[m]) for m in METHODS if m in outcomes}
    d_true = [rig.ground_truth_deformability(lab.spec) for lab in labels]
    d_meas = [float(lab.observation[1]) for lab in labels]
    d_err = np.array([m / t - 1.0 for m, t in zip(d_meas, d_true, strict=True)])
    results = {
        "schema_version": 1,
        "run": str(args.run),
        "objects": source,
        "n_objects": len(labels),
        "backend": cfg.env.backend,
        "sb3_trained_on": getattr(sb3, "backend", None) if sb3 is not None else None,
        "methods": methods,
        "probe": {"median_abs_d_error": float(np.median(np.abs(d_err))),
                  "p90_abs_d_error": float(np.percentile(np.abs(d_err), 90))},
        "refinement_curve": curve,
        "outside_table_hull_rate": float(np.mean(outside)),
        "wall_time_s": time.perf_counter() - t_start,
    }
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "results.json", results)
    _write_per_object(out / "per_object.csv", labels, oracle, d_true, outcomes, outside)
    report = write_report(out, results, labels, d_true, commands, oracle, outcomes)
    print_summary(results)
    LOG.info("report: %s (results.json, per_object.csv, plots) in %.1f s", report,
             time.perf_counter() - t_start)
    return 0


def _write_per_object(path: Path, labels, oracle, d_true, outcomes, outside) -> None:
    buf = io.StringIO()
    methods = [m for m in METHODS if m in outcomes]
    cols = ["object", "shape", "mass_kg", "spring_stiffness_n_per_m", "friction", "weight_n",
            "measured_d_n_per_m", "true_d_n_per_m", "oracle_force_n", "outside_hull"]
    for m in methods:
        cols += [f"{m}_command_n", f"{m}_outcome"]
    w = csv.writer(buf)
    w.writerow(cols)
    for i, lab in enumerate(labels):
        s = lab.spec
        row = [s.content_hash(), s.shape, s.mass_kg, s.spring_stiffness_n_per_m, s.friction,
               float(lab.observation[0]), float(lab.observation[1]), d_true[i], oracle[i],
               outside[i]]
        for m in methods:
            row += [outcomes[m][i].command, outcomes[m][i].outcome]
        w.writerow(row)
    atomic_write_text(path, buf.getvalue())


if __name__ == "__main__":
    sys.exit(main())
