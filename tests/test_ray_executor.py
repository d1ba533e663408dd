"""The executor choice without Ray: its checks, the local pool's order and result hand-off,
the label cache filling label by label, and Ray never imported unless chosen."""

from __future__ import annotations

import argparse
import importlib.util
import operator
import subprocess
import sys

import pytest

import softgrasp.envs.labels.oracle_labels as oracle_labels
from softgrasp.envs.labels.executors import ExecutorSettings
from softgrasp.envs.labels.parallel import map_jobs
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.rig.oracle import OracleSettings
from softgrasp.envs.rig.trial import TrialSettings
from softgrasp.experiments.cli import (
    UsageError,
    add_executor_flags,
    executor_kind,
    executor_settings,
)
from tests.test_cli import ROOT
from tests.test_cli_errors import fails

SPECS = [ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 800.0, friction=0.6),
         ObjectSpec("box", (0.05, 0.04, 0.03), 0.08, 600.0, friction=0.6)]
ENV = {"backend": "particles", "object_family": "train", "max_force_n": 10.0,
       "trial_settings": TrialSettings(squeeze_settle_s=0.1, lift_duration_s=0.3, hold_s=0.1)}
ORACLE = OracleSettings(max_force_n=30.0, tol=0.05)


@pytest.mark.parametrize("kind, address", [("local", "auto"), ("ray", "auto"), ("ray", "local"),
                                           ("ray", "10.0.0.7:6379"),
                                           ("ray", "ray://head-node:10001")])
def test_executor_settings_take_what_ray_init_takes(kind, address):
    assert ExecutorSettings(kind, address).ray_address == address


@pytest.mark.parametrize("kind, address, message", [
    ("dask", "auto", "executor='dask' is unknown; allowed: ('local', 'ray')"),
    ("ray", "10.0.0.7", "ray_address='10.0.0.7' is not a Ray address"),
    ("ray", "ray://", "ray_address='ray://' is not a Ray address"),
    ("ray", "http://head:8265", "ray_address='http://head:8265' is not a Ray address"),
])
def test_executor_settings_name_a_bad_value(kind, address, message):
    with pytest.raises(ValueError, match="^" + message.replace("(", r"\(").replace(")", r"\)")):
        ExecutorSettings(kind, address)


def test_the_executor_flag_takes_only_the_executors():
    parser = argparse.ArgumentParser()
    add_executor_flags(parser)
    args = parser.parse_args(["--executor", "ray", "--ray-address", "ray://head:10001"])
    if importlib.util.find_spec("ray") is None:
        with pytest.raises(UsageError, match=r"needs Ray: pip install -e '\.\[ray\]'"):
            executor_settings(args)
    else:
        assert executor_settings(args) == ExecutorSettings("ray", "ray://head:10001")
    assert executor_settings(parser.parse_args([])) == ExecutorSettings()
    with pytest.raises(argparse.ArgumentTypeError, match="'dask' is unknown; allowed"):
        executor_kind("dask")


def test_the_cli_refuses_a_bad_ray_address_in_one_line(tmp_path):
    line = fails(str(ROOT / "train.py"), "--out", str(tmp_path / "r"), "--executor", "ray",
                 "--ray-address", "head")
    assert "ray_address='head' is not a Ray address" in line


def test_the_local_pool_hands_on_each_result_and_returns_them_in_order():
    arrived: list[int] = []
    out = map_jobs(operator.mul, [1, 2, 3], workers=2, progress=False, shared=10,
                   on_result=lambda i, r: arrived.append(i))
    assert out == [10, 20, 30] and sorted(arrived) == [0, 1, 2]
    assert map_jobs(abs, [-1, 2], progress=False) == [1, 2]


def test_labels_reach_the_cache_one_by_one_and_a_rerun_resumes(tmp_path, monkeypatch):
    real = oracle_labels._label_spec
    calls: list[str] = []

    def stopped_at_the_second(ctx, spec):
        if calls:
            raise KeyboardInterrupt  # Ctrl-C (or a crash) while the second label runs
        calls.append(spec.content_hash())
        return real(ctx, spec)

    monkeypatch.setattr(oracle_labels, "_label_spec", stopped_at_the_second)
    with pytest.raises(KeyboardInterrupt):
        oracle_labels.label_objects(SPECS, ENV, oracle=ORACLE, cache_dir=tmp_path,
                                    progress=False)
    cached = list(tmp_path.glob("label-*.json"))
    assert len(cached) == 1 and SPECS[0].content_hash() in cached[0].name

    def counted(ctx, spec):
        calls.append(spec.content_hash())
        return real(ctx, spec)

    monkeypatch.setattr(oracle_labels, "_label_spec", counted)
    labels = oracle_labels.label_objects(SPECS, ENV, oracle=ORACLE, cache_dir=tmp_path,
                                         progress=False)
    assert calls[1:] == [SPECS[1].content_hash()]  # only the unfinished label was computed
    assert [lab.spec for lab in labels] == SPECS and all(lab.feasible for lab in labels)
    assert len(list(tmp_path.glob("label-*.json"))) == 2


def test_ray_is_imported_only_when_chosen():
    code = ("import sys, train, evaluate\n"
            "from softgrasp.envs.labels.parallel import map_jobs, start_executor\n"
            "from softgrasp.envs.labels.executors import LOCAL\n"
            "start_executor(LOCAL, 2)\n"
            "assert map_jobs(abs, [-1, 2], progress=False) == [1, 2]\n"
            "print('ray' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, check=True, timeout=120).stdout.split()
    assert out[-1] == "False"


def test_a_trial_pass_lost_for_good_counts_as_diverged_trials():
    from softgrasp.experiments.scoring import _lost_pass

    outcomes, shakes = _lost_pass((SPECS[0], (1.0, 2.5), "force"), RuntimeError("worker died"))
    assert [o.command for o in outcomes] == [1.0, 2.5]
    assert all(o.diverged and not o.success and "worker died" in o.error for o in outcomes)
    assert [s.accel_held_m_s2 for s in shakes] == [0.0, 0.0]
