"""The fast schedule within the accuracy budget on the golden set (slow: the reference runs
at a quarter of the exact step, about 2 minutes on two cores)."""

from __future__ import annotations

import pytest

from softgrasp.envs import accuracy_budget as budget

pytestmark = pytest.mark.slow


def test_fast_schedule_keeps_the_accuracy_budget_on_the_golden_set():
    objects = budget.golden_set(7)
    assert len(objects) >= 40
    reference = budget.read_all(objects, "exact", budget.REFERENCE_DT_FRACTION, workers=2)
    fast = budget.read_all(objects, "fast", workers=2)
    out = budget.compare(fast, reference)
    s = out["summary"]
    over = [(row["name"], {k: row[k] for k in budget.BUDGET}, row["error"])
            for row in out["objects"] if row["error"] or any(
                row[k] > limit for k, limit in budget.BUDGET.items())]
    assert s["ok"], (s, over)
    assert s["outcomes"]["trials"] == len(objects) * len(budget.COMMAND_FACTORS)
    # What pays: the probes take at most half the exact schedule's steps (a quarter of
    # the reference's).
    steps = sum(r["steps"] for r in out["objects"])
    assert steps <= 0.5 * sum(r["reference_steps"] for r in out["objects"]) / 4
