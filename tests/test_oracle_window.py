"""The oracle against a fine force sweep: F* is the lowest success, no window goes unseen."""

from __future__ import annotations

import pytest

from benchmarks.bench_oracle_window import QUICK_ORACLE, judge, objects
from softgrasp.envs.rig.setup import RigSetup

CASES = objects(per_group=7)  # train, unseen, and the soft heavy end (k <= 300, m >= 0.15)


@pytest.mark.slow
@pytest.mark.parametrize("group, spec", CASES, ids=[f"{g}-{s.shape}-{i}"
                                                    for i, (g, s) in enumerate(CASES)])
def test_the_oracle_finds_the_window_a_fine_sweep_finds(group, spec):
    r = judge(spec, RigSetup("particles"), QUICK_ORACLE, n_forces=25)
    assert r["feasible"], r["reason"]  # every one of these objects has a window
    assert r["agree"], r  # no sweep force below F* / (1 + tol) lifts it
    assert r["outcomes"]["success"] > 0 and r["monotone"]
