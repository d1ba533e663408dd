"""docs/calibration.md's generated block: each track's calibrated rows against the targets
they were asked to meet, and each learner's reliability against its nominal levels.

Read from the published results files, never typed by hand, as results.md's blocks are.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from softgrasp.experiments.reporting.reliability_figure import (
    JUDGED_LEVELS,
    TOLERANCE_POINTS,
    reliability,
)

BLOCK = "calibration"
TARGETS: dict[str, dict[str, tuple[float, float, float | None]]] = {
    "default": {"table": (0.98, 0.03, None), "sb3": (0.97, 0.05, None)},
    "paper_displacement": {"table": (0.95, 0.08, None), "sb3": (0.95, 0.10, None)},
    "household": {"table": (0.95, 0.12, 0.01), "sb3": (0.95, 0.15, None)},
}
"""Track (results file stem) -> learner -> (least success, most median excess, most crush
share) the calibrated rows were asked for."""
ROWS = {"table": ("table_calibrated", "table_online"), "sb3": ("sb3_calibrated", "sb3_online")}
TRACK_NAMES = {"quick": "quick demo", "quick_material": "quick demo, material objects",
               "default": "paper-force", "default_material": "paper-force, material objects",
               "paper_displacement": "paper-displacement",
               "paper_displacement_material": "paper-displacement, material objects",
               "household": "household", "household_material": "household, material items",
               "generic": "generic objects", "generic_curve": "generic objects, two-slope key",
               "bullet": "PyBullet (small)",
               "bullet_material": "PyBullet (small), material objects"}
"""Results file stem -> the track's name, in the README headline's order (publish.TRACKS)."""


def _pct(v: float | None) -> str:
    return "–" if v is None else f"{100 * v:.1f}%"


def _met(row: dict[str, Any], target: tuple[float, float, float | None]) -> str:
    success, excess, crush = target
    misses = []
    if row["success_rate"] < success:
        misses.append("success")
    if row.get("median_excess_force") is None or row["median_excess_force"] > excess:
        misses.append("excess")
    if crush is not None and row["crush_rate"] > crush:
        misses.append("crush")
    return "met" if not misses else "not met: " + ", ".join(misses)


def targets_table(files: dict[str, Path]) -> list[str]:
    """One row per (track, calibrated row): what it reached, what was asked, met or not."""
    lines = ["| track | row | success | median excess | crush | asked | |",
             "|---|---|---|---|---|---|---|"]
    for stem, learners in TARGETS.items():
        if stem not in files:
            continue
        methods = json.loads(files[stem].read_text())["methods"]
        for learner, target in learners.items():
            success, excess, crush = target
            asked = f"≥ {_pct(success)}, ≤ {_pct(excess)}" + (
                f", crush ≤ {_pct(crush)}" if crush is not None else "")
            for name in ROWS[learner]:
                r = methods.get(name)
                if r is None:
                    lines.append(f"| {TRACK_NAMES[stem]} | {name} | – | – | – | {asked} |"
                                 " not run |")
                    continue
                lines.append(f"| {TRACK_NAMES[stem]} | {name} | {_pct(r['success_rate'])} |"
                             f" {_pct(r.get('median_excess_force'))} |"
                             f" {_pct(r['crush_rate'])} | {asked} | {_met(r, target)} |")
    return lines


def deviation_table(files: dict[str, Path]) -> list[str]:
    """Per track and learner, success minus nominal at each judged level (points), and
    whether every one lies within the tolerance below nominal, or above it."""
    lines = []
    for stem, path in files.items():
        rel = reliability(json.loads(path.read_text()))
        if rel is None:
            continue
        levels = [lv for lv in rel["levels"]
                  if JUDGED_LEVELS[0] - 1e-9 <= lv <= JUDGED_LEVELS[1] + 1e-9]
        if not lines:
            lines = ["| track | learner | " + " | ".join(f"{100 * lv:g}%" for lv in levels)
                     + " | within tolerance |", "|---|---|" + "---|" * (len(levels) + 1)]
        for name, row in rel["learners"].items():
            gaps = [100 * (s - lv) for s, lv in zip(row["success_rate"], rel["levels"],
                                                    strict=True) if lv in levels]
            ok = all(g >= -TOLERANCE_POINTS for g in gaps)
            worst = min(gaps)
            lines.append(f"| {TRACK_NAMES.get(stem, stem)} | {name} | "
                         + " | ".join(f"{g:+.1f}" for g in gaps)
                         + f" | {'yes' if ok else f'no: {worst:+.1f} points at worst'} |")
    return lines


def block(files: list[Path]) -> str:
    """docs/calibration.md's block from the results files that carry calibrated rows."""
    by_stem = {p.stem: p for p in sorted(files)
               if json.loads(p.read_text()).get("calibration")}
    lines = [f"<!-- results:{BLOCK} -->",
             "The calibrated rows at 1 − α = 95% against the targets asked of them (unseen"
             " objects, every feasible one counted; the online rows prequential):", "",
             *targets_table(by_stem), "",
             "Success minus the nominal level, in points, at each level from 80% to 95%"
             f" (the tolerance: {TOLERANCE_POINTS:g} points below, or above):", "",
             *deviation_table(by_stem),
             f"<!-- /results:{BLOCK} -->"]
    return "\n".join(lines)
