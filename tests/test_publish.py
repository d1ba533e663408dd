"""README's results blocks are generated from docs/results/*.json and must match them."""

from __future__ import annotations

import json

import pytest

from evaluation.publish import README, RESULTS_DIR, block, render


def test_every_readme_results_block_matches_its_results_file():
    files = sorted(RESULTS_DIR.glob("*.json"))
    assert files, "docs/results holds no results file"
    readme = README.read_text()
    assert render(readme, files) == readme, "stale: run python -m evaluation.publish"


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


def test_every_figure_the_readme_shows_exists():
    import re

    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", README.read_text())
    assert links
    missing = [link for link in links if not (README.parent / link).is_file()]
    assert not missing, missing


def test_provenance_names_a_command_that_runs_from_the_root():
    from evaluation.provenance import ROOT, provenance

    module = provenance([str(ROOT / "evaluation" / "grip_force_eval.py"), "--config", "c.yaml"])
    assert module["command"] == "python -m evaluation.grip_force_eval --config c.yaml"
    assert provenance([str(ROOT / "train.py"), "--out", "r"])["command"] == (
        "python train.py --out r")
    # benchmarks/ is no package: its scripts put the root on sys.path themselves
    assert provenance([str(ROOT / "benchmarks" / "bench_speed.py")])["command"] == (
        "python benchmarks/bench_speed.py")
