"""Evaluate a training run on unseen objects: table against policy against the oracle.

    python evaluate.py --run runs/NAME [--objects configs/objects/unseen.yaml | PATH]
                       [--n-objects N] [--seed S] [--backend bullet|particles]
                       [--workers N] --out reports/NAME [--strict]
                       [--executor local|ray [--ray-address ADDR]]

Read top to bottom: the run's settings and learners → test objects → their probe
observations and oracle forces F* → each method's command → a real grasp trial with it →
scores → results.json, per_object.csv, report.md with plots, and a summary on the terminal.
An objects-file entry that is no usable object is a not-scored row with its reason (the
others run); ``--strict`` refuses the whole file instead.
"""

from __future__ import annotations

import argparse
import copy
import json
import logging
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from softgrasp.agents.learning_table import LearningTable
from softgrasp.envs.labels.oracle_labels import OracleLabel, feasible, label_objects
from softgrasp.envs.labels.parallel import start_executor
from softgrasp.envs.model.families import RefusedObject, load_family, read_objects_file
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.rig.setup import RigSetup
from softgrasp.envs.squeeze_lift import SqueezeLiftEnv
from softgrasp.envs.util.files import atomic_write_json, read_json
from softgrasp.envs.util.yaml_io import load_yaml
from softgrasp.experiments import calibrated
from softgrasp.experiments.cli import (
    UsageError,
    add_debug_flag,
    add_executor_flags,
    backend_name,
    check_writable,
    checked,
    executor_settings,
    non_negative_int,
    positive_int,
    setup_logging,
)
from softgrasp.experiments.config import TrainConfig, load_config, on_backend, trained_backend
from softgrasp.experiments.methods import SUPERVISED_FILE, build_methods
from softgrasp.experiments.provenance import PROVENANCE_FILE, provenance
from softgrasp.experiments.reporting.report import print_summary, save_figure, write_report
from softgrasp.experiments.reporting.shake_figure import SHAKE_CAPTION, shake_figure
from softgrasp.experiments.reporting.train_figures import plot_dependence
from softgrasp.experiments.results import (
    SCHEMA_VERSION,
    friction_error_summary,
    object_counts,
    probe_error_summary,
    write_per_object,
)
from softgrasp.experiments.run_lock import hold
from softgrasp.experiments.scoring import (
    METHODS,
    PREQUENTIAL,
    TrialJob,
    decide,
    recursive_refinement,
    run_trials,
    score,
    squeeze_force_n,
)

LOG = logging.getLogger("softgrasp.evaluate")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", type=Path, required=True, help="a run directory from train.py")
    p.add_argument("--objects", default=None,
                   help="family name or YAML (family or 'objects:' list); default: the run's")
    p.add_argument("--n-objects", type=positive_int, default=None,
                   help="objects drawn from a family (>= 1)")
    p.add_argument("--seed", type=non_negative_int, default=None,
                   help="seed of the drawn objects")
    p.add_argument("--backend", type=backend_name, default=None,
                   help="physics backend of the test probes and trials: bullet or particles"
                        " (default: the run's, its config's env.backend)")
    p.add_argument("--workers", type=positive_int, default=2, help="processes (>= 1)")
    add_executor_flags(p)
    p.add_argument("--out", type=Path, required=True, help="report directory")
    p.add_argument("--cache-dir", type=Path, default=None,
                   help="oracle label cache (default: the run's ../oracle_cache)")
    p.add_argument("--strict", action="store_true",
                   help="refuse an objects file with any unusable entry (default: such an"
                        " entry is a not-scored row with its reason, and the others run)")
    p.add_argument("--no-progress", action="store_true")
    add_debug_flag(p)
    return p.parse_args(argv)


def prepare(args: argparse.Namespace) -> tuple[TrainConfig, LearningTable, list, tuple, Any,
                                               Any]:
    """Check the run, the objects, --out and the cache before any work; return the run's
    config, table, training labels, the test specs with the refused objects-file entries,
    the SB3 agent after RL and before it (its warm start) and the supervised regressor
    (each None when the run has none)."""
    run: Path = args.run
    for name in ("config.yaml", "learning_table.json", "labels.json"):
        if not (run / name).is_file():
            raise UsageError(f"--run {run} holds no {name}: is it a train.py run directory?")
    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {args.out} is a file, not a report directory")
    cfg = on_backend(load_config(run / "config.yaml"), args.backend)
    table = LearningTable.load(run / "learning_table.json")
    train_labels = training_labels(run / "labels.json")
    specs = test_objects(args.objects or cfg.evaluate.objects,
                         args.n_objects or cfg.evaluate.n_objects,
                         cfg.evaluate.seed if args.seed is None else args.seed, args.strict)
    check_writable(args.out, "--out")
    check_writable(cache_dir(args), "--cache-dir" if args.cache_dir else
                   "the oracle cache (--cache-dir, default: the run's ../oracle_cache)")
    supervised = None
    if (run / SUPERVISED_FILE).is_file():
        from softgrasp.agents.supervised_regressor import SupervisedRegressor

        supervised = SupervisedRegressor.load(run / SUPERVISED_FILE)
    sb3 = sb3_warm = None
    if (run / "sb3_model.zip").is_file():
        from softgrasp.agents.sb3.regressor import META_FILE, WARM_START_DIR, SB3Regressor

        sb3 = SB3Regressor.load(run)
        if (run / WARM_START_DIR / META_FILE).is_file():
            sb3_warm = SB3Regressor.load(run / WARM_START_DIR)
    elif (run / "state.json").is_file() and json.loads(
            (run / "state.json").read_text()).get("sb3") == "done":
        raise UsageError(f"{run}: its state says the SB3 agent was trained, but"
                         " sb3_model.zip is missing")
    return cfg, table, train_labels, specs, (sb3, sb3_warm), supervised


def training_labels(path: Path) -> list[OracleLabel]:
    """A run's labels.json; ``UsageError`` naming the file and the entry when it is not."""
    data = read_json(path, "training labels")
    if not isinstance(data, list):
        raise UsageError(f"training labels {path} must hold a list of labels; retrain the run")
    labels = []
    for i, entry in enumerate(data):
        try:
            labels.append(OracleLabel.from_dict(entry))
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            raise UsageError(f"training labels {path}: entry {i} is no oracle label"
                             f" ({type(exc).__name__}: {exc}); retrain the run") from None
    return labels


def test_objects(source: str, n: int, seed: int, strict: bool = False
                 ) -> tuple[list[ObjectSpec], list[RefusedObject]]:
    """Specs from an objects file (``objects:`` list) or drawn from a family, and the
    objects-file entries that are no usable object (``strict``: refuse the file for one)."""
    path = Path(source)
    if path.suffix in (".yaml", ".yml") and path.is_file():
        data = load_yaml(path, "objects file")
        if isinstance(data, dict) and "objects" in data:
            entries = read_objects_file(path)
            refused = [e for e in entries if isinstance(e, RefusedObject)]
            specs = [e for e in entries if isinstance(e, ObjectSpec)]
            if refused and (strict or not specs):
                why = ("--strict refuses it" if strict else "no object is left to score")
                raise UsageError(f"{path}: {len(refused)} of {len(entries)} objects are"
                                 f" unusable and {why}; the first: {refused[0].reason}")
            for r in refused:
                LOG.warning("not scored: %s", r.reason)
            return specs, refused
    family = load_family(source)
    rng = np.random.default_rng(seed)
    return [family.sample(rng) for _ in range(n)], []


def cache_dir(args: argparse.Namespace) -> Path:
    """The oracle label cache: --cache-dir, or the run's ../oracle_cache."""
    return args.cache_dir or args.run.parent / "oracle_cache"


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    setup_logging()
    # One report per --out at a time (experiments/run_lock.py).
    with checked("evaluate.py", args.debug, lambda: hold(args.out)):
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    progress = not args.no_progress
    t_start = time.perf_counter()

    # -- the run: its settings and learners, and the test objects (all checked first) -------
    cfg, table, train_labels, (specs, refused), (sb3, sb3_warm), supervised = checked(
        "evaluate.py", args.debug, lambda: prepare(args))
    executor = checked("evaluate.py", args.debug,
                       lambda: start_executor(executor_settings(args), args.workers))
    env_kwargs = cfg.env_kwargs()
    env = SqueezeLiftEnv(**env_kwargs)  # builds no physics: the rig setup and the spaces
    rig, command_max = env.rig_setup, env.command_max
    skipped = {}
    if sb3 is None:
        skipped["sb3"] = f"{args.run} holds no sb3_model.zip (trained with --agents table)"
        LOG.warning("sb3 not evaluated: %s", skipped["sb3"])

    # -- test objects, their probe and oracle F* (every requested object is counted) ------
    source = args.objects or cfg.evaluate.objects
    requested = label_objects(specs, env_kwargs, workers=args.workers,
                              oracle_batch_size=cfg.oracle.batch_size,
                              oracle=cfg.oracle.settings, cache_dir=cache_dir(args),
                              progress=progress, desc="test objects: oracle F*",
                              executor=executor)
    counts = object_counts(requested, refused)
    for item in counts["excluded"][len(refused):]:  # the refused ones were named at the start
        LOG.warning("not scored: %s %s: %s", item["shape"], item["object"], item["reason"])
    labels = feasible(requested)
    if not labels:
        raise SystemExit(f"none of the {len(requested)} test objects could be lifted by any"
                         " force: nothing to score (see the reasons above)")
    oracle = [lab.force_n for lab in labels]

    # -- each method's command from the probe observation ------------------------------------
    mu_nominal = load_family(cfg.env.object_family).documented_friction
    methods_ = build_methods(cfg, table, train_labels, mu_nominal, command_max, sb3,
                             supervised, sb3_warm)
    skipped.update(methods_.skipped)
    deciders = methods_.deciders
    commands, times = {}, {}
    for name, method in deciders.items():
        cmds, dt = decide(method, labels)
        commands[name] = [float(np.clip(c, 0.0, command_max)) for c in cmds]
        times[name] = dt
    outside = [table.retrieve(lab.observation).outside_hull for lab in labels]
    d_idx = table.observation_names.index("deformability_n_per_m")

    # -- the calibrated learners: each margin from held-out training labels -----------------
    cal, why = None, ""
    if cfg.evaluate.calibrated:
        cal_settings = cfg.evaluate.calibration
        travel = cfg.env.control_mode == "displacement"
        try:
            calibrated.check_enough(cal_settings, train_labels, travel)
            holdout = []
            if sb3 is not None and cal_settings.holdout_objects:
                holdout = label_objects(
                    calibrated.holdout_specs(cal_settings, load_family(cfg.env.object_family),
                                             cfg.seed),
                    env_kwargs, workers=args.workers, oracle_batch_size=cfg.oracle.batch_size,
                    oracle=cfg.oracle.settings, cache_dir=cache_dir(args), progress=progress,
                    desc="held-out training-family objects: oracle F*", executor=executor)
            cal = calibrated.prepare(cal_settings, table, train_labels, labels,
                                     travel, command_max, supervised, sb3, holdout,
                                     cfg.env.object_family, sb3_warm)
            commands.update(cal.commands)
            times.update(cal.times)
        except calibrated.TooFewLabels as exc:
            why = str(exc)
    else:
        why = "evaluate.calibrated is false in the run's config"
    for base_name, rows in calibrated.ROWS.items():
        if cal is None or base_name not in {c.name for c in cal.learners}:
            reason = why if cal is None else f"the run holds no {base_name} learner"
            skipped.update(dict.fromkeys(rows, reason))
    if cal is None:
        LOG.warning("calibrated learners not evaluated: %s", why)

    # -- a real grasp trial with every command (one batched pass per object) ----------------
    names = list(commands)
    jobs = [TrialJob(lab.spec, tuple(commands[m][i] for m in names), rig, cfg.env.control_mode)
            for i, lab in enumerate(labels)]
    trials = run_trials(jobs, workers=args.workers, progress=progress, executor=executor)
    outcomes = {m: [trials[i][0][j] for i in range(len(labels))] for j, m in enumerate(names)}
    shakes = {m: [trials[i][1][j] for i in range(len(labels))] for j, m in enumerate(names)}

    # -- the table refined recursively on the test stream, scored prequentially -------------
    curve: list[dict] = []
    if cfg.env.control_mode == "force":
        recursive = copy.deepcopy(table)
        rec_out, rec_times, curve = recursive_refinement(recursive, labels, rig,
                                                         cfg.evaluate.refine_rounds, progress)
        outcomes["table_recursive"], times["table_recursive"] = rec_out, rec_times
        commands["table_recursive"] = [o.command for o in rec_out]
    else:
        skipped["table_recursive"] = ("the recursion refines the stored force; in"
                                      " displacement control it would have to refine travel")
    if cal is not None:  # online coverage on the test stream, prequential as the recursion
        online, online_times, states = calibrated.online_stream(
            cal.learners, cal.base, cal.difficulty, labels, rig, cfg.evaluate.calibration.alpha,
            command_max, cfg.env.control_mode, progress)
        for base_name, got in online.items():
            outcomes[calibrated.ROWS[base_name][1]] = got
            times[calibrated.ROWS[base_name][1]] = online_times[base_name]

    # -- scores and the probe's D error (every probed object, scored or not) ----------------
    methods = {m: score(outcomes[m], oracle, times[m], shakes.get(m))
               for m in METHODS if m in outcomes}
    calibration = None
    if cal is not None:
        calibration = calibrated.summary(cal, states)
        calibration["reliability"] = calibrated.reliability(
            cal, labels, rig, cfg.env.control_mode, command_max, methods, args.workers,
            progress, executor)
    truth, no_truth = ground_truths(rig, [lab for lab in requested if lab.probe_ok])
    probed = [lab for lab in requested if lab.spec.content_hash() in truth]
    d_true = [truth.get(lab.spec.content_hash(), math.nan) for lab in requested]
    results = {
        "schema_version": SCHEMA_VERSION,
        "run": _relative(args.run),
        "objects": source,
        "backend": cfg.env.backend,
        "trained_backend": trained_backend(args.run),
        "sb3_trained_on": getattr(sb3, "backend", None) if sb3 is not None else None,
        "counts": counts,
        "methods": methods,
        "methods_skipped": skipped,
        "probe": {**probe_error_summary([float(lab.observation[d_idx]) for lab in probed],
                                        [truth[lab.spec.content_hash()] for lab in probed]),
                  "no_truth": no_truth, "friction": _friction_errors(requested, table)},
        "table_recursive_scoring": PREQUENTIAL,
        "calibration": calibration,
        "refinement_curve": curve,
        "control_mode": cfg.env.control_mode,
        "baselines": methods_.baselines,
        "outside_table_hull_rate": float(np.mean(outside)),
        "provenance": _provenance(args.run),
        "wall_time_s": time.perf_counter() - t_start,
    }
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "results.json", results)
    write_per_object(out / "per_object.csv", requested, d_true,
                     [m for m in METHODS if m in outcomes], outcomes, outside, shakes,
                     _index(table, "friction"), refused)
    d_scored = [truth.get(lab.spec.content_hash(), math.nan) for lab in labels]
    # In displacement control a command is a travel: the figure shows the force it squeezed.
    shown = commands if cfg.env.control_mode == "force" else {
        m: [squeeze_force_n(o) for o in outcomes[m]] for m in commands}
    more = [("Shake test: the acceleration each grasp held", save_figure(
        shake_figure(outcomes, shakes, oracle, cfg.trial.lift_peak_accel_m_s2()),
        out / "shake.png"), SHAKE_CAPTION),
        ("The dependence the paper claims, on the training labels", plot_dependence(
            out, train_labels, table.observation_names, cfg.env.control_mode).name,
         "F*/W across the run's training labels against the measured D and against"
         " friction (the figure's own caption says more).")]
    report = write_report(out, results, labels, d_scored, shown, oracle, outcomes, more)
    print_summary(results)
    LOG.info("report: %s (results.json, per_object.csv, plots) in %.1f s", report,
             time.perf_counter() - t_start)
    return 0


def ground_truths(rig: RigSetup, labels: list[OracleLabel]) -> tuple[dict[str, float],
                                                                     list[dict]]:
    """Each probed object's true D by content hash, and the objects whose truth could not
    be computed (with why): one object's failure never stops the evaluation."""
    truth, missing = {}, []
    for lab in labels:
        try:
            truth[lab.spec.content_hash()] = rig.ground_truth_deformability(lab.spec)
        except Exception as exc:  # noqa: BLE001 - reported per object in results.json
            missing.append({"object": lab.spec.content_hash(), "shape": lab.spec.shape,
                            "reason": f"{type(exc).__name__}: {exc}"})
    return truth, missing


def _index(table: LearningTable, name: str) -> int | None:
    return table.observation_names.index(name) if name in table.observation_names else None


def _friction_errors(labels: list[OracleLabel], table: LearningTable) -> dict | None:
    """The slip probe's error on every probed test object, where the track observes it."""
    if "friction" not in table.observation_names:
        return None
    k = table.observation_names.index("friction")
    probed = [lab for lab in labels if lab.probe_ok]
    return friction_error_summary([float(lab.observation[k]) for lab in probed],
                                  [lab.spec.friction for lab in probed])


def _provenance(run: Path) -> dict:
    """This command and the run's train command, with the commit each ran at."""
    here = provenance()
    train_file = run / PROVENANCE_FILE
    trained = json.loads(train_file.read_text()) if train_file.is_file() else {}
    return {"commands": [trained.get("command", "(train command not recorded)"),
                         here["command"]],
            "commit": here["commit"], "train_commit": trained.get("commit"),
            "dirty": bool(here["dirty"] or trained.get("dirty"))}


def _relative(path: Path) -> str:
    """``path`` relative to the working directory when it lies below it."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


if __name__ == "__main__":
    sys.exit(main())
