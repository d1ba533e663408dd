"""Every sentence of the docs that says a test checks something names that test, as
``tests/test_x.py::test_name``, and the named test exists.

The docs' claims are collected from docs/*.md and the README: a unit of text (a paragraph, a
list item or a table row) that says "tested", "(test)", "a test ...", "tests check ..." or
names a test file must name each test it means, and each named test must be a function of
that file. A sentence in a file whose owner words it otherwise is listed with its tests in
``CLAIMS_ELSEWHERE``, and must still be there.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [*sorted((ROOT / "docs").glob("*.md")), ROOT / "README.md"]
# A test named as docs name one: the file and, after "::", the test function.
TEST_REF = re.compile(r"tests/(test_\w+\.py)(?:::(\w+))?")
# The words by which a sentence says a test checks something.
CLAIM = re.compile(
    r"tests/test_\w+\.py|\btested\b|\(tests?\)|\(tests?, |\bexactness tests?\b|\bthese tests\b"
    r"|\ba test (?:checks?|fails?|keeps?|covers?|reads?|asserts?|compares?)\b"
    r"|\btests? (?:checks?|compares?|keeps?|covers?|asserts?)\b|\bchecked by\b", re.I)
# Claims worded in files this test does not reword: (file, sentence) -> the tests behind it.
CLAIMS_ELSEWHERE: dict[tuple[str, str], tuple[str, ...]] = {
    ("README.md", "A test reads the imports and fails on a cycle or on an import from a room"
                  " above."): ("tests/test_layout.py::test_no_import_cycle",
                               "tests/test_layout.py::test_no_import_from_a_room_above"),
    ("docs/results.md", "(a test fails when a block and its file disagree)"): (
        "tests/test_publish.py::test_every_results_block_matches_its_results_file",),
}


def _units(text: str) -> list[str]:
    """Paragraphs, with each list item and table row a unit of its own, on one line."""
    units = []
    for block in re.split(r"\n\s*\n", text):
        lines: list[str] = []
        for line in block.splitlines():
            if lines and re.match(r"\s*(?:\||[-*] |\d+\. )", line):
                units.append(" ".join(lines))
                lines = []
            lines.append(line.strip())
        if lines:
            units.append(" ".join(lines))
    return units


def _tests_in(file_name: str) -> set[str]:
    """The test functions of tests/``file_name``: module level and in classes."""
    tree = ast.parse((ROOT / "tests" / file_name).read_text())
    return {node.name for node in ast.walk(tree)
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
            and node.name.startswith("test_")}


def _claims() -> list[tuple[str, str]]:
    """(file, unit) for every unit of the docs that makes a claim about a test."""
    return [(str(doc.relative_to(ROOT)), unit) for doc in DOCS
            for unit in _units(doc.read_text()) if CLAIM.search(unit)]


def _elsewhere(doc: str, unit: str) -> bool:
    return any(doc == d and sentence in unit for d, sentence in CLAIMS_ELSEWHERE)


def test_the_docs_make_claims_about_tests():
    # The collector sees the claims it is meant to check (a regex gone wrong sees none).
    assert len(_claims()) >= 25
    assert len({doc for doc, _ in _claims()}) >= 8


@pytest.mark.parametrize(("doc", "unit"), _claims(), ids=lambda v: v[:40])
def test_every_claim_names_the_tests_it_means_and_they_exist(doc, unit):
    if _elsewhere(doc, unit):
        return  # test_claims_elsewhere_are_there_and_their_tests_exist
    refs = TEST_REF.findall(unit)
    assert refs, f"{doc}: name the test as tests/test_x.py::test_name in: {unit[:200]}"
    for file_name, name in refs:
        assert (ROOT / "tests" / file_name).is_file(), f"{doc}: no tests/{file_name}"
        assert name, (f"{doc}: tests/{file_name} is named without its test; write"
                      f" tests/{file_name}::test_name in: {unit[:200]}")
        assert name in _tests_in(file_name), f"{doc}: tests/{file_name} has no {name}"


@pytest.mark.parametrize(("doc", "sentence"), list(CLAIMS_ELSEWHERE))
def test_claims_elsewhere_are_there_and_their_tests_exist(doc, sentence):
    text = " ".join((ROOT / doc).read_text().split())
    assert sentence in text, f"{doc} no longer says {sentence!r}: update CLAIMS_ELSEWHERE"
    for ref in CLAIMS_ELSEWHERE[doc, sentence]:
        file_name, name = TEST_REF.fullmatch(ref).groups()
        assert name in _tests_in(file_name), f"{ref} does not exist"


def test_a_missing_test_or_a_bare_file_is_caught():
    # The checks above on claims made up here: a renamed test and a file named alone fail.
    assert "test_no_import_cycle" in _tests_in("test_layout.py")
    assert "test_no_such_test" not in _tests_in("test_layout.py")
    bare = "The layout is checked (`tests/test_layout.py`)."
    assert CLAIM.search(bare) and TEST_REF.findall(bare) == [("test_layout.py", "")]
    assert CLAIM.search("the same episode (tested on both backends)")
    assert not CLAIM.search("on the test objects of the unseen family")
