"""The calibrated learners' reliability in the report and the published docs: the figure, its
table and shortfall sentence, the rows' place in the methods table, and that results files
written before calibration publish exactly as before. No physics: results dicts only."""

from __future__ import annotations

import copy
import json
import re

import matplotlib
import pytest

from softgrasp.experiments.scoring import CALIBRATED_ROWS

matplotlib.use("Agg")

from softgrasp.experiments.reporting import publish  # noqa: E402
from softgrasp.experiments.reporting.publish import (  # noqa: E402
    RESULTS_DIR,
    RESULTS_MD,
    block,
    headline,
    write_reliability_figure,
)
from softgrasp.experiments.reporting.reliability_figure import (  # noqa: E402
    CALIBRATED_GLOSSARY,
    reliability_figure,
    reliability_markdown,
    shortfall,
)
from softgrasp.experiments.reporting.report import (  # noqa: E402
    method_order,
    methods_table_markdown,
    print_summary,
    write_report,
)
from softgrasp.experiments.scoring import METHODS  # noqa: E402
from tests.test_report import _overlapping_tick_labels  # noqa: E402

LEVELS = [0.8, 0.85, 0.9, 0.95, 0.99]
BASES = {"table_interpolated": "table", "sb3": "sb3", "supervised": "supervised"}
"""Base learner -> its rows' prefix, in the methods table's order."""
# supervised misses 90% by 6 points, the largest judged shortfall; sb3's 9 points at 99% is
# larger but outside the judged levels, and table_interpolated is within the tolerance.
SUCCESS = {"table_interpolated": [0.81, 0.84, 0.89, 0.94, 0.99],
           "supervised": [0.80, 0.86, 0.84, 0.95, 0.98],
           "sb3": [0.85, 0.88, 0.92, 0.96, 0.90]}


def quick() -> dict:
    """The published quick demo as a file written before calibration: no calibration block
    and none of the calibrated rows."""
    results = json.loads((RESULTS_DIR / "quick.json").read_text())
    results.pop("calibration", None)
    ours = {row for rows in CALIBRATED_ROWS.values() for row in rows}
    results["methods"] = {m: r for m, r in results["methods"].items() if m not in ours}
    results["methods_skipped"] = {m: r for m, r in results["methods_skipped"].items()
                                  if m not in ours}
    return results


def calibrated(results: dict, success: dict[str, list[float]] | None = None) -> dict:
    """``results`` with evaluate.py's calibration block and the calibrated rows added."""
    out = copy.deepcopy(results)
    success = success or SUCCESS
    out["calibration"] = {
        "alpha": 0.05,
        "learners": {m: {"calibration_set": "5-fold cross-validation on 200 training labels",
                         "n": 200, "method": "local", "cv_success": 0.95,
                         "cv_median_margin": 0.06, "rate": 0.02, "crush_side": True,
                         "window_too_narrow": 3} for m in BASES},
        "reliability": {"levels": LEVELS, "learners": {
            m: {"n": 30, "success_rate": success[m],
                "median_excess_force": [0.03, 0.04, None if m == "sb3" else 0.05, 0.07, 0.12],
                "crush_rate": [0.0] * len(LEVELS)} for m in BASES}},
    }
    for base, prefix in BASES.items():
        row = dict(out["methods"][base])
        out["methods"][f"{prefix}_calibrated"] = {**row, "success_rate": 1.0,
                                                  "median_excess_force": 0.001}
        out["methods"][f"{prefix}_online"] = {**row, "final_alpha": 0.031}
    return out


def test_the_figure_is_drawn_saved_and_legible(tmp_path):
    import matplotlib.pyplot as plt

    results = calibrated(quick())
    fig = reliability_figure(results)
    success, excess = fig.axes
    for ax in (success, excess):
        assert ax.get_xlabel() and ax.get_ylabel() and ax.get_title()
        assert "%" in ax.get_xlabel() and "%" in ax.get_ylabel()
        assert [t.get_text() for t in ax.get_xticklabels()] == ["80", "85", "90", "95", "99"]
        assert len([line for line in ax.get_lines() if line.get_marker() != "None"]) == 3
    labels = [t.get_text() for t in excess.get_legend().get_texts()]  # one, for both panels
    assert all(any(m in t for t in labels) for m in BASES)
    assert any("tolerance" in t for t in labels)
    fig.tight_layout()
    assert _overlapping_tick_labels(fig) == []
    plt.close(fig)
    path = write_reliability_figure("quick", results, tmp_path / "figures")
    assert path == tmp_path / "figures" / "quick_reliability.png"
    assert path.is_file() and path.stat().st_size > 0


def test_a_results_file_without_calibration_draws_and_says_nothing(tmp_path):
    assert reliability_figure(quick()) is None
    assert reliability_markdown(quick()) == []
    assert write_reliability_figure("quick", quick(), tmp_path) is None
    assert list(tmp_path.iterdir()) == []


def test_the_table_has_a_row_per_learner_a_column_per_level_and_the_worst_shortfall():
    lines = reliability_markdown(calibrated(quick()))
    table = [line for line in lines if line.startswith("|")]
    header, rows = table[0], table[2:]
    assert header == "| learner | 80% | 85% | 90% | 95% | 99% |"
    assert [r.split(" | ")[0].lstrip("| ") for r in rows] == list(BASES)
    assert all(r.count(" / ") == len(LEVELS) for r in rows)
    assert "| supervised | 80.0% / 3.0% | 86.0% / 4.0% | 84.0% / 5.0% |" in rows[2]
    assert "92.0% / –" in rows[1]  # no success-level excess: a dash, not a crash
    name, level, points = shortfall(calibrated(quick()))
    assert (name, level) == ("supervised", 0.9) and points == pytest.approx(6.0)
    text = " ".join(lines)
    assert "supervised at 90%, 6.0 percentage points (success 84.0%)" in text
    assert "5-fold cross-validation on 200 training labels" in text


def test_no_learner_more_than_three_points_below_is_said():
    kept = {m: [max(s, v - 0.02) for s, v in zip(rates, LEVELS, strict=True)]
            for m, rates in SUCCESS.items()}
    text = " ".join(reliability_markdown(calibrated(quick(), kept)))
    assert "No learner falls more than 3 percentage points below nominal" in text
    assert "supervised's 2.0 points at 90%" in text


def test_calibrated_rows_follow_their_base_learner_in_the_tables(capsys):
    results = calibrated(quick())
    order = method_order(results)
    assert order == [m for m in METHODS if m in results["methods"]]  # the figures' order
    for base, prefix in BASES.items():
        at = order.index(base)
        assert at < order.index(f"{prefix}_calibrated") < order.index(f"{prefix}_online")
    assert method_order(quick()) == list(quick()["methods"])  # an old file keeps its order
    unknown = {**results, "methods": {**results["methods"], "new_row": results["methods"]["sb3"]}}
    assert method_order(unknown)[-1] == "new_row"  # shown, not dropped
    table = methods_table_markdown(results, timing=False).splitlines()
    assert [row.split(" | ")[0].lstrip("| ") for row in table[2:]] == order
    print_summary(results)
    printed = capsys.readouterr().out
    assert all(m in printed for m in order)


def test_the_report_adds_the_figure_its_table_and_the_rows_glossary(tmp_path, monkeypatch):
    import tests.test_report as fake

    # The fake's per-method commands predate the calibrated rows: calibrated() adds them.
    monkeypatch.setattr(fake, "METHODS", tuple(m for m in METHODS if m not in CALIBRATED_GLOSSARY))
    results, *rest = fake.fake_inputs()
    with_cal = calibrated(results)
    md = write_report(tmp_path, with_cal, *rest).read_text()
    assert (tmp_path / "reliability.png").stat().st_size > 0
    assert "![Figure 4](reliability.png)" in md and "## Figure 5. Recursive" in md
    assert "| learner | 80% | 85% | 90% | 95% | 99% |" in md
    glossary = md.split("## Glossary")[1]
    assert "**table_calibrated**" in glossary and "(here 95%)" in glossary
    assert "**sb3_online**" in glossary and "α_t ended at 3.1%" in glossary
    assert all(f"**{m}**" in glossary for m in METHODS)
    (tmp_path / "plain").mkdir()
    text = write_report(tmp_path / "plain", results, *rest).read_text()
    assert "reliability" not in text and "| table_calibrated |" not in text
    assert "(here 95%)" not in text and "α_t ended" not in text
    assert not (tmp_path / "plain" / "reliability.png").exists()


def _published(name: str) -> str:
    text = RESULTS_MD.read_text()
    start = text.index(f"<!-- results:{name} -->")
    end = text.index(f"<!-- /results:{name} -->") + len(f"<!-- /results:{name} -->")
    return text[start:end]


def test_a_block_without_calibration_is_what_was_published():
    for path in sorted(RESULTS_DIR.glob("*.json")):
        assert block(path.stem, json.loads(path.read_text())) == _published(path.stem)


def test_a_block_with_calibration_adds_the_table_and_the_figure_link():
    plain, cal = block("quick", quick()), block("quick", calibrated(quick()))
    assert "| learner | 80% | 85% | 90% | 95% | 99% |" in cal
    assert "\n![reliability](results/figures/quick_reliability.png)\n" in cal
    # The methods table is the first table: a blank line keeps the two apart.
    assert "\n\nCalibrated learners, success / median excess" in cal
    ours = ("| table_calibrated", "| table_online", "| sb3_calibrated", "| sb3_online",
            "| supervised_calibrated", "| supervised_online")
    before = [line for line in cal.split("\n\nCalibrated learners")[0].splitlines()
              if not line.startswith(ours)]
    assert before == plain.splitlines()[:-1]  # the old block, its rows and then the new lines
    for prefix in BASES.values():
        assert f"| {prefix}_calibrated |" in cal and f"| {prefix}_online |" in cal


def test_the_headline_never_takes_a_calibrated_row_for_a_baseline(tmp_path):
    path = tmp_path / "quick.json"
    path.write_text(json.dumps(calibrated(quick())))
    text = headline([path])
    bare = tmp_path / "bare" / "quick.json"
    bare.parent.mkdir()
    bare.write_text(json.dumps(quick()))
    plain = headline([bare])
    baseline = re.compile(r"\| ([a-z_]+): [^|]+ \|$", re.M)  # the last column
    assert baseline.findall(text) == baseline.findall(plain)  # calibrated rows are no baseline
    assert not re.search(r"_(calibrated|online)", text)


def test_publishing_draws_the_figure_and_check_does_not(tmp_path, monkeypatch, capsys):
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "results.md").write_text(RESULTS_MD.read_text())
    (docs / "README.md").write_text(publish.README.read_text())
    monkeypatch.setattr(publish, "RESULTS_MD", docs / "results.md")
    monkeypatch.setattr(publish, "README", docs / "README.md")
    monkeypatch.setattr(publish, "FIGURES_DIR", docs / "results" / "figures")
    path = tmp_path / "quick.json"
    path.write_text(json.dumps(calibrated(quick())))
    figure = docs / "results" / "figures" / "quick_reliability.png"
    assert publish.main(["--check", str(path)]) == 1
    assert not figure.exists() and "figure missing" in capsys.readouterr().out
    assert publish.main([str(path)]) == 0
    assert figure.stat().st_size > 0
    assert "results/figures/quick_reliability.png" in (docs / "results.md").read_text()
    assert publish.main(["--check", str(path)]) == 0
