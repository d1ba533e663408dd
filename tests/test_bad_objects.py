"""One bad object never stops an evaluation: it becomes a not-scored row with its reason.

Each test failed before its fix: one unusable entry refused a whole objects file; a label
or a trial had no time budget (teddy2_VHACD_CHs.obj ran on PyBullet for 400 s with no
result), and PyBullet's soft-body loader hung, past any budget, on lattices whose pieces
meet only at single nodes.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from softgrasp.envs.labels.oracle_labels import label_objects
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.bullet.loadable import check_loadable, edge_connected_pieces
from softgrasp.envs.rig.oracle import OracleSettings
from softgrasp.envs.rig.setup import RigSetup
from softgrasp.envs.rig.trial import TrialSettings
from softgrasp.envs.util import time_budget
from softgrasp.experiments.results import object_counts
from tests.test_cli import ROOT
from tests.test_cli_errors import BOX, evaluate, fake_run

SPEC = ObjectSpec("box", (0.05, 0.05, 0.05), 0.1, 800.0)
QUICK = TrialSettings(squeeze_settle_s=0.1, lift_duration_s=0.3, hold_s=0.1)
# No time at all: every budget check fails, at the first step it guards.
NONE_S = 1e-9


# -- an objects file with bad entries -------------------------------------------------------
def test_bad_entries_are_not_scored_rows_and_the_others_run(tmp_path):
    import trimesh

    torn = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    torn.update_faces(np.arange(len(torn.faces)) > 1)  # one side of the box torn off
    torn.export(tmp_path / "open.obj")
    objects = tmp_path / "objects.yaml"
    objects.write_text("objects:\n" + "\n".join(f"  - {e}" for e in [
        BOX, BOX.replace("0.1", "-0.1"),
        BOX.replace("shape: box", "shape: mesh, mesh_path: open.obj"), "42",
        BOX.replace("mass_kg: 0.1", "mass_kg: 0.08")]) + "\n")
    out = tmp_path / "report"
    proc = subprocess.run([sys.executable, *evaluate(fake_run(tmp_path / "run"), "--objects",
                                                     str(objects), "--out", str(out),
                                                     "--workers", "1")],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    counts = json.loads((out / "results.json").read_text())["counts"]
    assert counts["requested"] == 5 and counts["refused"] == 3 and counts["scored"] == 2
    reasons = {e["object"]: e["reason"] for e in counts["excluded"]}
    assert reasons["objects[1]"].startswith("objects[1]: mass_kg=-0.1 is outside the allowed")
    assert "is not watertight" in reasons["objects[2]"] and "convex hull" in reasons["objects[2]"]
    assert reasons["objects[3]"].startswith("objects[3]=42 must be a mapping of ObjectSpec")
    with (out / "per_object.csv").open() as fh:
        rows = {r["object"]: r for r in csv.DictReader(fh)}
    assert len(rows) == 5
    assert rows["objects[1]"]["scored"] == "False" and rows["objects[1]"]["mass_kg"] == "-0.1"
    assert rows["objects[2]"]["reason"] == reasons["objects[2]"]
    assert sum(r["scored"] == "True" for r in rows.values()) == 2
    assert "not scored: objects[1]: mass_kg=-0.1" in proc.stderr


# -- time budgets, on both backends ---------------------------------------------------------
def test_budgets_are_settings_checked_at_construction_and_change_no_cache_key():
    for make in (lambda v: TrialSettings(time_budget_s=v),
                 lambda v: OracleSettings(label_budget_s=v)):
        for bad in (0.0, -1.0, float("nan")):
            with pytest.raises(ValueError, match=r"budget_s=.* is outside the allowed range"):
                make(bad)
    # The label cache keys on these reprs: a budget changes no label that finishes.
    assert repr(TrialSettings(time_budget_s=5.0)) == repr(TrialSettings())
    assert repr(OracleSettings(label_budget_s=5.0)) == repr(OracleSettings())


@pytest.mark.parametrize("backend", ["particles", "bullet"])
def test_a_label_past_its_budget_is_a_not_scored_row(backend):
    env = {"backend": backend, "max_force_n": 10.0, "trial_settings": QUICK}
    (label,) = label_objects([SPEC], env, oracle=OracleSettings(label_budget_s=NONE_S),
                             progress=False)
    assert not label.feasible and not label.probe_ok
    assert label.infeasible_reason.startswith("label exceeded its time budget of 1e-09 s")
    assert label.infeasible_reason.endswith("in the probe")
    (excluded,) = object_counts([label])["excluded"]
    assert excluded["reason"] == label.infeasible_reason


@pytest.mark.parametrize("backend", ["particles", "bullet"])
def test_a_trial_past_its_budget_is_diverged_saying_so(backend):
    from dataclasses import replace

    rig = RigSetup(backend, trial=replace(QUICK, time_budget_s=NONE_S))
    (outcome,) = rig.grasp_trials(SPEC, [2.0])
    assert outcome.diverged
    assert outcome.error.startswith("trial exceeded its time budget of 1e-09 s")
    (fine,) = RigSetup(backend, trial=QUICK).grasp_trials(SPEC, [2.0])
    assert not fine.diverged


# A stiff, light ellipsoid of the unseen family: 10 mm of palm travel into it blows the
# simulation up, 2.4 mm lifts it (both at the displacement track's default trial).
STIFF = ObjectSpec("ellipsoid", (0.0577, 0.0484, 0.0762), 0.0805, youngs_modulus_pa=1.49e6,
                   retardation_time_s=1.31e-4, friction=0.6)


def _timeless(outcomes):
    return [replace(o, wall_time_s=0.0) for o in outcomes]


def test_a_diverging_command_costs_only_its_own_trial():
    rig = RigSetup("particles")
    gentle, crushing = 0.0024, 0.01
    alone = [rig.shake_trials(STIFF, [c], "displacement")[0][0] for c in (gentle, crushing)]
    assert [o.outcome for o in alone] == ["success", "diverged"]
    together, shakes = rig.shake_trials(STIFF, [gentle, crushing], "displacement")
    assert _timeless(together) == _timeless(alone) and not shakes[0].diverged
    assert _timeless(rig.grasp_trials(STIFF, [gentle, crushing], "displacement")) == _timeless(
        [rig.grasp_trials(STIFF, [c], "displacement")[0] for c in (gentle, crushing)])


def test_a_label_budget_running_out_in_a_trial_ends_the_label_not_the_trial():
    rig = RigSetup("particles", trial=QUICK)
    with time_budget.limit(NONE_S, "label"), pytest.raises(
            time_budget.TimeBudgetExceeded, match="label exceeded its time budget"):
        rig.grasp_trials(SPEC, [2.0])
    time_budget.check()  # the budgets closed with their blocks


# -- meshes PyBullet's loader hangs on are refused before it is called -----------------------
@pytest.mark.parametrize("tets, nodes, pieces, free", [
    ([[0, 1, 2, 3]], 4, 1, 0),
    ([[0, 1, 2, 3]], 5, 1, 1),                  # a node in no tetrahedron: hangs
    ([[0, 1, 2, 3], [1, 4, 5, 6]], 7, 2, 0),    # two that share one node: hangs
    ([[0, 1, 2, 3], [4, 5, 6, 7]], 8, 2, 0),    # two that share none: hangs
    ([[0, 1, 2, 3], [1, 2, 4, 5]], 6, 1, 0),    # an edge: loads
    ([[0, 1, 2, 3], [1, 2, 3, 4]], 5, 1, 0),    # a face: loads
])
def test_edge_connected_pieces(tets, nodes, pieces, free):
    assert edge_connected_pieces(np.array(tets), nodes) == (pieces, free)
    if (pieces, free) != (1, 0):
        with pytest.raises(ValueError, match="pybullet.loadSoftBody never returns"):
            check_loadable(np.array(tets), nodes, "a test mesh")


def test_teddy2_at_5_cm_is_refused_on_bullet_instead_of_hanging():
    data = Path(pytest.importorskip("pybullet_data").getDataPath())
    code = (
        "import sys\n"
        "from softgrasp.envs.labels.oracle_labels import label_objects\n"
        "from softgrasp.envs.model.objects import ObjectSpec\n"
        "s = ObjectSpec('mesh', (0.05, 0.05, 0.05), 0.1, 800.0, mesh_path=sys.argv[1])\n"
        "(lab,) = label_objects([s], {'backend': 'bullet'}, progress=False)\n"
        "print(lab.infeasible_reason)\n"
    )
    # A subprocess with a timeout: were the check lost, the test fails instead of hanging.
    out = subprocess.run([sys.executable, "-c", code, str(data / "teddy2_VHACD_CHs.obj")],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    reason = out.stdout.strip().splitlines()[-1]
    assert reason.startswith("the probe failed: ValueError: mesh of size (0.05, 0.05, 0.05):")
    assert "meet only at single nodes" in reason and "backend='particles'" in reason
