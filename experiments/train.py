"""Train the learners of the minimum grasp force: the paper's learning table and an SB3 agent.

    python train.py --config configs/quick.yaml --out runs/quick [--agents table,supervised,sb3]
                    [--workers N] [--executor local|ray [--ray-address ADDR]]
                    [--set key=value ...] [--resume]

Read top to bottom: settings → seeding → training objects → oracle labels (the paper's
phase I: probe, then iterative lifting) → learning table → SB3 agent → learning curves.
Ctrl-C writes a checkpoint; ``--resume`` continues from it. Every file is written
atomically, so an interrupted run never leaves a half-written one.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import logging
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from softgrasp.agents.learning_table import LearningTable
from softgrasp.envs.labels.executors import ExecutorSettings
from softgrasp.envs.labels.oracle_labels import OracleLabel, feasible, label_objects
from softgrasp.envs.labels.parallel import start_executor
from softgrasp.envs.model.families import load_family
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv
from softgrasp.envs.util.files import atomic_write_json, atomic_write_text
from softgrasp.experiments.cli import (
    UsageError,
    add_debug_flag,
    add_executor_flags,
    check_writable,
    checked,
    executor_settings,
    positive_int,
    setup_logging,
)
from softgrasp.experiments.config import TrainConfig, load_config, shipped_configs, to_dict
from softgrasp.experiments.methods import SUPERVISED_FILE
from softgrasp.experiments.provenance import PROVENANCE_FILE, provenance
from softgrasp.experiments.reporting.train_figures import plot_learning_curves
from softgrasp.experiments.run_lock import LOCK_NAME, hold

AGENTS = ("table", "supervised", "sb3")
# Share of the labels held out to draw the table's learning curve (never used to build it).
CURVE_HOLDOUT = 0.25
CURVE_POINTS = 6
LOG = logging.getLogger("softgrasp.train")


DEFAULT_CONFIG = Path("quick")
"""The shipped quick config (``configs/quick.yaml``), found by name from any folder."""


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", type=Path, default=None,
                   help="experiment config: a path, or a shipped config's name"
                        f" ({', '.join(shipped_configs())}; default {DEFAULT_CONFIG}; with"
                        " --resume: the run's own, which a different --config may not replace)")
    p.add_argument("--out", type=Path, required=True, help="run directory")
    p.add_argument("--agents", default="table,supervised,sb3",
                   help="comma-separated: table, supervised, sb3")
    p.add_argument("--workers", type=positive_int, default=2,
                   help="processes for oracle labels (>= 1)")
    add_executor_flags(p)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set sb3.total_timesteps=500")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run")
    p.add_argument("--cache-dir", type=Path, default=None,
                   help="oracle label cache (default: <out>/../oracle_cache)")
    p.add_argument("--no-progress", action="store_true", help="hide progress bars")
    add_debug_flag(p)
    return p.parse_args(argv)


def prepare(args: argparse.Namespace) -> tuple[tuple[str, ...], TrainConfig, dict]:
    """Check everything the user asked for before any work: agents, the run directory, the
    config (every section, sb3's included) and --resume; return agents, config and state."""
    agents = tuple(a.strip() for a in args.agents.split(",") if a.strip())
    bad = [a for a in agents if a not in AGENTS]
    if bad or not agents:
        raise UsageError(f"--agents {args.agents!r}: choose from {AGENTS}")
    run: Path = args.out
    if run.exists() and not run.is_dir():
        raise UsageError(f"--out {run} is a file, not a run directory")
    saved = run / "config.yaml"
    if not args.resume:
        if run.exists() and any(p.name != LOCK_NAME for p in run.iterdir()):
            raise UsageError(f"{run} already holds a run: pass --resume to continue it, or a"
                             " new --out")
        return agents, load_config(args.config or DEFAULT_CONFIG, args.overrides), {}
    if not saved.is_file():
        raise UsageError(f"--resume: {run} holds no run (no config.yaml); drop --resume to"
                         " start one there")
    cfg = load_config(saved)
    asked = load_config(args.config, args.overrides) if args.config else (
        load_config(saved, args.overrides))
    if to_dict(asked) != to_dict(cfg):
        field = next(k for k in to_dict(cfg) if to_dict(cfg)[k] != to_dict(asked)[k])
        raise UsageError(f"--resume continues the run's saved config {saved}, and the one"
                         f" asked for differs from it (in {field!r}); drop --config/--set, or"
                         " start a new --out")
    state_path = run / "state.json"
    return agents, cfg, json.loads(state_path.read_text()) if state_path.is_file() else {}


def table_learning_curve(labels: list[OracleLabel], names: tuple[str, ...],
                         cfg: TrainConfig) -> list[dict[str, float]]:
    """Median excess F/F* - 1 and success (F >= F*) on held-out labels, by table size (in
    displacement control of the retrieved travel over x*)."""
    good = feasible(labels)
    n_hold = max(1, int(round(CURVE_HOLDOUT * len(good))))
    if len(good) - n_hold < 2:
        return []
    held, pool = good[:n_hold], good[n_hold:]
    sizes = sorted({int(round(x)) for x in np.geomspace(2, len(pool), CURVE_POINTS)})
    rows = []
    for n in sizes:
        table = LearningTable.build(pool[:n], names, cfg.table)
        if cfg.env.control_mode == "displacement":
            ratio = np.array([table.retrieve(h.observation).palm_travel_m / h.palm_travel_m
                              for h in held])
        else:
            ratio = np.array([table.retrieve(h.observation).force_n / h.force_n for h in held])
        rows.append({"labels": n, "median_excess_force": float(np.median(ratio - 1.0)),
                     "success_rate": float(np.mean(ratio >= 1.0))})
    return rows


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    setup_logging()
    if not args.resume:  # a new run's config needs no --out: checked before it is made
        checked("train.py", args.debug,
                lambda: load_config(args.config or DEFAULT_CONFIG, args.overrides))
    # One run per --out at a time (experiments/run_lock.py), held before any check of it.
    with checked("train.py", args.debug, lambda: hold(args.out)):
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    agents, cfg, state = checked("train.py", args.debug, lambda: prepare(args))
    run: Path = args.out
    cache_dir = args.cache_dir or run.parent / "oracle_cache"
    checked("train.py", args.debug, lambda: check_writable(
        cache_dir, "--cache-dir" if args.cache_dir else
        "the oracle cache (--cache-dir, default: beside --out)"))
    executor = checked("train.py", args.debug,
                       lambda: start_executor(executor_settings(args), args.workers))
    state_path = run / "state.json"

    # -- settings, resolved and recorded ---------------------------------------------------------
    run.mkdir(parents=True, exist_ok=True)
    atomic_write_text(run / "config.yaml", yaml.safe_dump(to_dict(cfg), sort_keys=False))
    if not args.resume or not (run / PROVENANCE_FILE).is_file():
        atomic_write_json(run / PROVENANCE_FILE, provenance())
    LOG.info("run %s, config %s, seed %d%s", run,
             run / "config.yaml" if args.resume else args.config or DEFAULT_CONFIG, cfg.seed,
             " (resumed)" if args.resume else "")
    env_kwargs = cfg.env_kwargs()
    names = SqueezeLiftEnv(**env_kwargs).observation_names
    t0 = time.perf_counter()
    try:
        # -- training objects and their oracle labels (phase I a-c) ------------------------------
        family = load_family(cfg.env.object_family)
        rng = np.random.default_rng(cfg.seed)
        specs = [family.sample(rng) for _ in range(cfg.n_train_objects)]
        labels = label_objects(specs, env_kwargs, workers=args.workers,
                               oracle_batch_size=cfg.oracle.batch_size,
                               oracle=cfg.oracle.settings, cache_dir=cache_dir,
                               progress=not args.no_progress, desc="oracle labels (phase I)",
                               executor=executor)
        atomic_write_json(run / "labels.json", [lab.to_dict() for lab in labels])
        n_ok = len(feasible(labels))
        LOG.info("labelled %d objects (%d feasible) in %.1f s", len(labels), n_ok,
                 time.perf_counter() - t0)

        # -- the learning table (phase I d) ----------------------------------------------------
        table_rows: list[dict] = []
        if "table" in agents:
            table = LearningTable.build(labels, names, cfg.table)
            table.save(run / "learning_table.json")
            table_rows = table_learning_curve(labels, names, cfg)
            _write_csv(run / "table_curve.csv", table_rows)
            state["table"] = "done"
            LOG.info("learning table: %d entries -> %s", len(table), run / "learning_table.json")

        # -- the supervised regressor: learning without RL, on the same labels ---------------
        if "supervised" in agents:
            from softgrasp.agents.supervised_regressor import SupervisedRegressor

            target = "travel" if cfg.env.control_mode == "displacement" else "force"
            reg = SupervisedRegressor.fit(labels, names, cfg.supervised_settings(), target)
            reg.save(run / SUPERVISED_FILE)
            state["supervised"] = "done"
            LOG.info("supervised regressor (%s) -> %s", target, run / SUPERVISED_FILE)

        # -- the SB3 agent ---------------------------------------------------------------------
        sb3_csv = None
        if "sb3" in agents:
            sb3_csv = _train_sb3(cfg, env_kwargs, labels, run, state, args, executor)
        state["finished"] = True
    except KeyboardInterrupt:
        state["interrupted_at_s"] = time.perf_counter() - t0
        atomic_write_json(state_path, state)
        LOG.warning("interrupted: checkpoint in %s; continue with --resume", run)
        return 130
    atomic_write_json(state_path, state)
    png = plot_learning_curves(run, table_rows, sb3_csv)
    LOG.info("done in %.1f s; results in %s (learning curve %s)", time.perf_counter() - t0,
             run, png)
    return 0


def _train_sb3(cfg: TrainConfig, env_kwargs: dict, labels: list[OracleLabel], run: Path,
               state: dict, args: argparse.Namespace, executor: ExecutorSettings) -> Path:
    from softgrasp.agents.sb3.regressor import WARM_START_DIR, SB3Regressor

    settings = cfg.sb3_settings()
    checkpoint = run / "sb3_checkpoint"
    log_dir = run / "sb3_logs"
    if state.get("sb3") == "done" and (run / "sb3_model.zip").is_file():
        return log_dir / "sb3_progress.csv"
    if args.resume and checkpoint.is_dir():
        agent = SB3Regressor.load(checkpoint)
        LOG.info("resuming the SB3 agent from %s", checkpoint)
        resume = True
    else:
        agent = SB3Regressor(settings, env_kwargs)
        resume = False
    try:
        summary = agent.fit(feasible(labels), log_dir=log_dir, progress=not args.no_progress,
                            reset_num_timesteps=not resume,
                            warm_start_dir=run / WARM_START_DIR, executor=executor)
    except KeyboardInterrupt:
        agent.save(checkpoint)
        state["sb3"] = "interrupted"
        raise
    agent.save(run)
    shutil.rmtree(checkpoint, ignore_errors=True)  # the finished model supersedes it
    state["sb3"] = "done"
    atomic_write_json(run / "sb3_summary.json", summary)
    LOG.info("SB3 agent (%s, trained on %s) -> %s", settings.algorithm, cfg.env.backend,
             run / "sb3_model.zip")
    return log_dir / "sb3_progress.csv"


def _write_csv(path: Path, rows: list[dict]) -> None:
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())


if __name__ == "__main__":
    sys.exit(main())
