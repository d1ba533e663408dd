"""The results blocks of docs/results.md and the README's headline are generated from
docs/results/*.json and must match them."""

from __future__ import annotations

import json

import pytest

from softgrasp.experiments.reporting.publish import (
    README,
    RESULTS_DIR,
    RESULTS_MD,
    block,
    headline,
    render,
    render_readme,
)


def test_every_results_block_matches_its_results_file():
    files = sorted(RESULTS_DIR.glob("*.json"))
    assert files, "docs/results holds no results file"
    text = RESULTS_MD.read_text()
    assert render(text, files) == text, (
        "stale: run python -m softgrasp.experiments.reporting.publish")
    readme = README.read_text()
    assert render_readme(readme, files) == readme, (
        "stale README headline: run python -m softgrasp.experiments.reporting.publish")


def test_the_headline_has_a_row_per_track_from_its_file():
    files = sorted(RESULTS_DIR.glob("*.json"))
    text = headline(files)
    assert text.count("\n| [") == len(files)
    quick = json.loads((RESULTS_DIR / "quick.json").read_text())["methods"]
    table = quick["table_interpolated"]
    assert f"{100 * table['success_rate']:.1f}% / {100 * table['median_excess_force']:.1f}%" in text


def test_a_block_states_commands_commit_counts_and_tail():
    path = sorted(RESULTS_DIR.glob("*.json"))[0]
    results = json.loads(path.read_text())
    text = block(path.stem, results)
    prov = results["provenance"]
    assert prov["commit"] in text and all(c in text for c in prov["commands"])
    assert f"{results['counts']['requested']} requested" in text
    assert "p90" in text and "max" in text and "decision" not in text  # timing is not repeatable


def test_a_missing_block_is_an_error(tmp_path):
    path = sorted(RESULTS_DIR.glob("*.json"))[0]
    other = tmp_path / "nowhere.json"
    other.write_text(path.read_text())
    with pytest.raises(ValueError, match="no block"):
        render("# a README without blocks\n", [other])


def test_every_figure_and_link_of_the_docs_exists():
    import re

    missing = []
    for doc in (README, RESULTS_MD):
        links = re.findall(r"\]\(([^)#]+)\)", doc.read_text())
        assert links
        missing += [f"{doc.name}: {link}" for link in links
                    if "://" not in link and not (doc.parent / link).exists()]
    assert not missing, missing


def test_provenance_names_a_command_that_runs_from_the_root():
    from softgrasp.experiments.provenance import ROOT, provenance

    module = provenance([str(ROOT / "experiments" / "grip" / "evaluate.py"), "--config", "c.yaml"])
    assert module["command"] == "python -m softgrasp.experiments.grip.evaluate --config c.yaml"
    assert provenance([str(ROOT / "train.py"), "--out", "r"])["command"] == (
        "python train.py --out r")
    installed = provenance(["/somewhere/venv/bin/softgrasp-train", "--config", "quick"])
    assert installed["command"] == "softgrasp-train --config quick"
    # benchmarks/ is no package: its scripts put the root on sys.path themselves
    assert provenance([str(ROOT / "benchmarks" / "bench_speed.py")])["command"] == (
        "python benchmarks/bench_speed.py")
