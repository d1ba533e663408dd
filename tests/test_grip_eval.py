"""The GripForce-v0 experiment's bookkeeping: summaries, targets, the report and its block."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from softgrasp.experiments.grip.evaluate import summarize, targets
from softgrasp.experiments.grip.figures import (
    BLOCK_END,
    BLOCK_NAME,
    BLOCK_START,
    DOCS,
    FIGURE_DIR,
    FIGURES,
    PUBLISHED,
    RESULTS_PATH,
    block_body,
    publish,
    render,
    results_table,
)


def row(outcome: str, ratio: float, slip_m: float = 0.001, events: int = 1) -> dict:
    return {"outcome": outcome, "grip_over_min": ratio, "mean_grip_force_n": 2.0 * ratio,
            "mean_min_force_n": 2.0, "peak_strain": 0.01, "total_slip_m": slip_m,
            "slip_events": events, "steps": 100, "error": None}


def test_summary_counts_outcomes_and_takes_ratios_over_successes():
    s = summarize([row("success", 1.1), row("success", 1.5), row("slipped", 0.5),
                   row("crushed", 9.0)])
    assert s["success_rate"] == 0.5 and s["success"] == 2
    assert (s["slipped"], s["dropped"], s["crushed"]) == (1, 0, 1)
    assert s["median_grip_over_min"] == pytest.approx(1.3)
    assert s["median_grip_force_n"] == pytest.approx(2.6)
    assert s["median_total_slip_mm"] == pytest.approx(1.0)


def test_targets_judge_the_best_learned_controller_against_the_reflex():
    summary = {"slip_reflex": summarize([row("success", 1.4)] * 3 + [row("crushed", 1.0)]),
               "sb3_a": summarize([row("success", 1.3)] * 4),
               "sb3_b": summarize([row("success", 1.1)] * 3 + [row("dropped", 0.4)])}
    t = targets(summary, ["sb3_a", "sb3_b"])
    assert t == {"controller": "sb3_a", "holds_98": True, "grip_at_most_reflex": True,
                 "grip_at_most_1_2_min": False, "crushes_at_most_reflex": True}
    assert targets(summary, []) == {}


def test_results_table_has_a_row_per_controller_and_dashes_for_nan(tmp_path):
    summary = {"a": summarize([row("slipped", 0.5)]), "b": summarize([row("success", 1.2)])}
    assert math.isnan(summary["a"]["median_grip_over_min"])
    table = results_table({"summary": summary})
    lines = table.splitlines()
    assert len(lines) == 4 and lines[2].startswith("| a | 0.0% | 1 |") and "–" in lines[2]
    assert lines[3].startswith("| b | 100.0% | 0 |") and "| 1.20 |" in lines[3]


def _tiny_results() -> dict:
    return {"provenance": {"commit": "abc", "dirty": False, "command": "python x"},
            "config": {"test_family": "unseen", "backend": "particles",
                       "train_family": "train",
                       "rl": {"algorithms": ["SAC"], "total_timesteps": 5, "bc_episodes": 1}},
            "summary": {"slip_reflex": summarize([row("success", 1.4)])},
            "targets": {}, "table_entries": 3,
            "timings": {"labels_s": 1, "train_s": 2, "evaluate_s": 3, "total_s": 6}}


def test_publish_rewrites_only_the_block(tmp_path):
    results = _tiny_results()
    path = tmp_path / "results.json"
    path.write_text(json.dumps(results))
    doc = tmp_path / "doc.md"
    doc.write_text(f"before\n{BLOCK_START}\nold\n{BLOCK_END}\nafter\n")
    publish(path, doc)
    text = doc.read_text()
    assert text.startswith("before\n") and text.endswith(f"{BLOCK_END}\nafter\n")
    assert "old" not in text and "| slip_reflex | 100.0% |" in text and "`abc`" in text


def test_a_named_block_is_rewritten_and_the_other_kept(tmp_path):
    path = tmp_path / "results.json"
    path.write_text(json.dumps(_tiny_results()))
    doc = tmp_path / "doc.md"
    other = f"{BLOCK_START}\nold\n{BLOCK_END}\n"
    doc.write_text(f"{other}<!-- material:results -->\nold\n<!-- /material:results -->\n")
    publish(path, doc, block="material")
    text = doc.read_text()
    assert text.startswith(other) and text.count("old") == 1 and "| slip_reflex |" in text


def test_figure_links_are_relative_to_each_document():
    results = _tiny_results()
    readme = block_body(results, Path("README.md"), FIGURE_DIR)
    doc = block_body(results, Path("docs/grip_force.md"), FIGURE_DIR)
    for _, name in FIGURES:
        assert f"](docs/grip_force/{name})" in readme and f"](grip_force/{name})" in doc
    assert "![" not in block_body(results, Path("README.md"))


def test_a_document_without_exactly_one_block_is_an_error():
    with pytest.raises(ValueError, match="exactly one"):
        render("no block here\n", _tiny_results(), Path("x.md"))


def test_published_blocks_match_the_results_file():
    """README's and docs/grip_force.md's blocks are what publish makes of the results file,
    and the figures they link exist: python -m softgrasp.experiments.grip.figures rewrites them."""
    root = Path(__file__).resolve().parents[1]
    assert PUBLISHED[0] == (BLOCK_NAME, RESULTS_PATH, FIGURE_DIR, DOCS)
    for run in PUBLISHED:
        results = json.loads((root / run.results_path).read_text())
        for doc in run.docs:
            text = (root / doc).read_text()
            assert render(text, results, doc, run.figure_dir, run.block) == text, (
                f"stale block {run.block} in {doc}")
        for _, name in FIGURES:
            assert (root / run.figure_dir / name).is_file()
