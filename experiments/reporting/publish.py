"""Published results tables, generated from results files: never typed by hand.

    python -m softgrasp.experiments.reporting.publish [docs/results/quick.json ...]  # rewrite
    python -m softgrasp.experiments.reporting.publish --check                    # exit 1 if stale

Each results file (a copy of an evaluate.py ``results.json``) fills the block of
docs/results.md between ``<!-- results:NAME -->`` and ``<!-- /results:NAME -->``, NAME being
the file's stem. The block states the commands and the commit that made the numbers (from
the file's ``provenance``), the counts of objects, the methods table and the probe's error
tail, and, for a run with calibrated learners, their reliability table and figure
(docs/results/figures/NAME_reliability.png, drawn from the file alone, so that publishing
redraws it and it cannot drift from the numbers). The README's ``results:headline`` block
is one row per track, from the same files.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any

from softgrasp.envs.util.files import atomic_write_text
from softgrasp.experiments.reporting import calibration_targets
from softgrasp.experiments.reporting.reliability_figure import (
    reliability,
    reliability_figure,
    reliability_markdown,
)
from softgrasp.experiments.reporting.report import methods_table_markdown, save_figure
from softgrasp.registration import ID_TABLE

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
RESULTS_MD = ROOT / "docs" / "results.md"
CALIBRATION_MD = ROOT / "docs" / "calibration.md"
RESULTS_DIR = ROOT / "docs" / "results"
FIGURES_DIR = RESULTS_DIR / "figures"
"""Where docs/results.md's figures are, linked relative to docs/ as ``results/figures/``."""
TRACKS = calibration_targets.TRACK_NAMES
"""Results file stem -> the track's name in the README's headline table, in this order."""
LEARNERS = ("table_interpolated", "sb3", "supervised")
"""The headline's learner columns; every other method but the learners' own variants (the
table's and SB3's, and each learner's calibrated rows, such as ``supervised_calibrated``) is
a baseline, of which the headline shows the one with the highest success."""
NOT_BASELINES = (*LEARNERS, "table_", "sb3")
"""Name prefixes of the rows that are learners, not baselines."""
COLUMNS = {"table_interpolated": "learning table", "table_online": "table, calibrated online",
           "sb3": "SB3", "supervised": "supervised"}
"""The headline's learner columns: row name -> header."""
HEADLINE = "headline"
ENVS = "envs"
ENV_SPEED = ROOT / "docs" / "env_speed.json"
"""Written by ``benchmarks/bench_ids.py --write``: each current id's steps/s."""


def _pct(v: float | None) -> str:
    return "–" if v is None else f"{100 * v:.1f}%"


def block(name: str, results: dict[str, Any]) -> str:
    """The README block of one results file."""
    prov = results.get("provenance") or {}
    c, p = results["counts"], results["probe"]
    commands = prov.get("commands") or [prov.get("command", "(not recorded)")]
    lines = [f"<!-- results:{name} -->",
             f"Made at commit `{prov.get('commit', 'unknown')}`"
             + (" (with uncommitted changes)" if prov.get("dirty") else "") + " by:", "",
             "```bash", *commands, "```", "",
             f"Test objects from `{results['objects']}` ({results['backend']} backend):"
             f" {c['requested']} requested, {c['scored']} scored, {c['infeasible']} infeasible,"
             f" {c['probe_failed']} probe failures.", ""]
    lines += [f"- not scored: {e['shape']} `{e['object']}`: {e['reason']}"
              for e in c["excluded"]]
    if c["excluded"]:
        lines.append("")
    lines += [methods_table_markdown(results, timing=False), "",
              f"Probe |D error| over {p['n']} objects: median {_pct(p['median_abs_d_error'])},"
              f" p90 {_pct(p['p90_abs_d_error'])}, max {_pct(p['max_abs_d_error'])};"
              f" {_pct(p['share_abs_d_error_above_10pct'])} of objects above 10%,"
              f" {_pct(p['share_abs_d_error_above_50pct'])} above 50%."
              f" table_recursive is scored {results['table_recursive_scoring']}."]
    mu = p.get("friction")
    if mu:
        lines.append(f"Friction probe |μ̂/μ − 1| over {mu['n']} objects: median"
                     f" {_pct(mu['median_abs_error'])}, p90 {_pct(mu['p90_abs_error'])}, max"
                     f" {_pct(mu['max_abs_error'])}; {_pct(mu['share_abs_error_above_10pct'])}"
                     " above 10%.")
    skipped = results.get("methods_skipped") or {}
    lines += [f"Not run: {m} ({why})." for m, why in skipped.items()]
    if reliability(results) is not None:
        lines += ["", *reliability_markdown(results), "",
                  f"![reliability](results/figures/{reliability_figure_name(name)})"]
    lines.append(f"<!-- /results:{name} -->")
    return "\n".join(lines)


def reliability_figure_name(name: str) -> str:
    """The file name of results file ``name``'s reliability figure in FIGURES_DIR."""
    return f"{name}_reliability.png"


def write_reliability_figure(name: str, results: dict[str, Any],
                             directory: Path) -> Path | None:
    """Draw results file ``name``'s reliability figure into ``directory`` from ``results``
    alone (no run directory needed); None, writing nothing, for a file without calibration."""
    fig = reliability_figure(results)
    if fig is None:
        return None
    directory.mkdir(parents=True, exist_ok=True)
    return directory / save_figure(fig, directory / reliability_figure_name(name))


def _cell(m: dict[str, Any] | None) -> str:
    if m is None:
        return "–"
    return f"{_pct(m['success_rate'])} / {_pct(m.get('median_excess_force'))}"


def headline(files: list[Path]) -> str:
    """The README's block: per track, success / median excess of the learners and of the
    strongest baseline (by success, then by the smaller excess)."""
    rows = ["| track | " + " | ".join(COLUMNS.values()) + " | strongest baseline |",
            "|---|" + "---|" * (len(COLUMNS) + 1)]
    by_name = {p.stem: p for p in files}
    for stem, track in TRACKS.items():
        if stem not in by_name:
            continue
        methods = json.loads(by_name[stem].read_text())["methods"]
        baselines = {k: v for k, v in methods.items() if not k.startswith(NOT_BASELINES)}
        best = max(baselines, key=lambda k: (baselines[k]["success_rate"],
                                             -(baselines[k].get("median_excess_force") or 0)))
        rows.append(f"| [{track}](docs/results.md) | "
                    + " | ".join(_cell(methods.get(k)) for k in COLUMNS)
                    + f" | {best}: {_cell(baselines[best])} |")
    return "\n".join([f"<!-- results:{HEADLINE} -->",
                      "Success / median excess over F* on unseen objects:", "", *rows,
                      f"<!-- /results:{HEADLINE} -->"])


def envs_table(speed: dict[str, Any]) -> str:
    """The README's block: the current ids, their backend, what a step is and the steps/s a
    CleanRL-style client gets (from ``speed``, bench_ids.py's file)."""
    prov = speed.get("provenance") or {}
    rows = ["| id | backend | one step is | steps/s |", "|---|---|---|---|"]
    for env_id, backend, step in ID_TABLE:
        got = speed["ids"].get(env_id)
        rows.append(f"| `{env_id}` | {backend} | {step} | "
                    f"{'–' if got is None else format(got['steps_per_s'], '.3g')} |")
    return "\n".join([f"<!-- results:{ENVS} -->", *rows, "",
                      "steps/s: a CleanRL-style PPO client (Gymnasium's SyncVectorEnv of 2,"
                      " NEXT_STEP autoreset, SqueezeLift with `grasps_per_episode=16`),"
                      f" `{prov.get('command', 'python benchmarks/bench_ids.py --write')}` at"
                      f" commit `{prov.get('commit', 'unknown')}`"
                      + (" (with uncommitted changes)" if prov.get("dirty") else "")
                      + " on a 2-core machine.",
                      f"<!-- /results:{ENVS} -->"])


def _replace(text: str, name: str, new: str, where: str) -> str:
    pattern = re.compile(rf"<!-- results:{re.escape(name)} -->.*?<!-- /results:"
                         rf"{re.escape(name)} -->", re.S)
    if not pattern.search(text):
        raise ValueError(f"{where} has no block <!-- results:{name} --> ...")
    return pattern.sub(lambda _m: new, text)


def render(results_md: str, files: list[Path]) -> str:
    """``results_md`` with the block of every file replaced (each block must already
    exist)."""
    for path in files:
        results_md = _replace(results_md, path.stem, block(path.stem,
                                                            json.loads(path.read_text())),
                              f"docs/results.md (for {path})")
    return results_md


def render_readme(readme: str, files: list[Path]) -> str:
    """``readme`` with its headline block made from ``files`` and its environment table
    from docs/env_speed.json."""
    readme = _replace(readme, HEADLINE, headline(files), "README.md")
    return _replace(readme, ENVS, envs_table(json.loads(ENV_SPEED.read_text())), "README.md")


def _shown(path: Path) -> str:
    """``path`` relative to the root where it is inside it: what a maintainer would type."""
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*", type=Path, help="results files (default: docs/results)")
    ap.add_argument("--check", action="store_true", help="only check that README is current")
    args = ap.parse_args(argv)
    files = args.files or sorted(RESULTS_DIR.glob("*.json"))
    every = sorted(RESULTS_DIR.glob("*.json"))
    targets = [(RESULTS_MD, lambda text: render(text, files)),
               (README, lambda text: render_readme(text, every)),
               (CALIBRATION_MD, lambda text: _replace(text, calibration_targets.BLOCK,
                                                      calibration_targets.block(every),
                                                      "docs/calibration.md"))]
    stale = []
    for path, make in targets:
        current = path.read_text()
        updated = make(current)
        if updated != current:
            stale.append(path)
            if not args.check:
                atomic_write_text(path, updated)
    drawn, missing = [], []
    for path in files:
        results = json.loads(path.read_text())
        if reliability(results) is None:
            continue
        if not args.check:  # redrawn every time: the figure is the file's, like its block
            drawn.append(write_reliability_figure(path.stem, results, FIGURES_DIR))
        elif not (FIGURES_DIR / reliability_figure_name(path.stem)).is_file():
            missing.append(FIGURES_DIR / reliability_figure_name(path.stem))
    if args.check:
        for path in stale:
            print(f"{_shown(path)}: results blocks are stale: run"
                  " python -m softgrasp.experiments.reporting.publish")
        for path in missing:  # a link in the block to no file; only publishing draws it
            print(f"{_shown(path)}: figure missing: run"
                  " python -m softgrasp.experiments.reporting.publish")
        return 1 if stale or missing else 0
    print(f"{len(files)} results block(s) from {[str(f) for f in files]}; rewritten:"
          f" {[_shown(p) for p in stale] or 'none (all current)'}"
          + (f"; figures drawn: {[_shown(p) for p in drawn]}" if drawn else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
