"""The Ray executor on a local Ray instance: the same labels and results as the local pool,
and a worker killed mid-run costs no label.

Slow (a Ray instance takes seconds to start and its workers more); skipped without Ray.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

import softgrasp.envs.labels.oracle_labels as oracle_labels  # noqa: E402
from softgrasp.envs.labels.executors import ExecutorSettings  # noqa: E402
from softgrasp.envs.labels.parallel import map_jobs  # noqa: E402
from softgrasp.envs.model.objects import ObjectSpec  # noqa: E402
from softgrasp.envs.util.files import strict_json  # noqa: E402
from tests.test_cli import ROOT, TINY  # noqa: E402

pytestmark = pytest.mark.slow
# Fields of results.json that are wall-clock timings or name the command line.
_NOT_COMPARED = ("wall_time_s", "decision_time_s", "provenance")
# How long the fault test waits for its first label job to start, s.
_START_TIMEOUT_S = 120.0


@pytest.fixture(scope="module")
def ray_address():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()


def _run(*args: str) -> None:
    proc = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]


def _comparable(value):
    """``value`` without the timing and command-line fields."""
    if isinstance(value, dict):
        return {k: _comparable(v) for k, v in value.items() if k not in _NOT_COMPARED}
    if isinstance(value, list):
        return [_comparable(v) for v in value]
    return value


def _train_and_evaluate(base: Path, *executor: str) -> Path:
    (base / "tiny.yaml").write_text(TINY)
    run = base / "runs" / "tiny"
    _run(str(ROOT / "train.py"), "--config", str(base / "tiny.yaml"), "--out", str(run),
         "--agents", "table", "--workers", "2", "--no-progress", *executor)
    _run(str(ROOT / "evaluate.py"), "--run", str(run), "--out", str(base / "report"),
         "--n-objects", "2", "--workers", "2", "--no-progress", *executor)
    return base


@pytest.fixture(scope="module")
def local_pool_run(tmp_path_factory) -> Path:
    return _train_and_evaluate(tmp_path_factory.mktemp("local"))


def test_ray_gives_the_local_pools_labels_and_results(ray_address, local_pool_run,
                                                      tmp_path):
    # The CLI joins the test's instance as it would a cluster (working_dir shipped).
    on_ray = _train_and_evaluate(tmp_path, "--executor", "ray", "--ray-address", ray_address)
    for name in ("runs/tiny/labels.json", "runs/tiny/learning_table.json",
                 "report/per_object.csv"):
        assert (on_ray / name).read_bytes() == (local_pool_run / name).read_bytes(), name
    # The run's folder differs (it is named in "run" and in a reason): the same name here.
    results = [json.loads((base / "report/results.json").read_text().replace(str(base), "B"))
               for base in (local_pool_run, on_ray)]
    assert _comparable(results[1]) == _comparable(results[0])
    assert len(list((on_ray / "runs/oracle_cache").glob("label-*.json"))) == 6 + 2


def _label_noting_the_pid(marks: str, ctx, spec):
    """The real label job, which first notes which worker process runs it."""
    with open(Path(marks) / f"{spec.content_hash()}-{os.getpid()}", "w"):
        pass
    return oracle_labels._label_spec(ctx, spec)


def test_a_worker_killed_mid_run_costs_no_label(ray_address, local_pool_run, tmp_path,
                                                monkeypatch):
    from softgrasp.experiments.config import load_config

    cfg = load_config(local_pool_run / "runs/tiny/config.yaml")
    expected = json.loads((local_pool_run / "runs/tiny/labels.json").read_text())
    specs = [ObjectSpec.from_dict(d["spec"]) for d in expected]
    marks = tmp_path / "marks"
    marks.mkdir()
    killed: list[str] = []

    def kill_the_first_worker() -> None:
        deadline = time.monotonic() + _START_TIMEOUT_S
        while not killed and time.monotonic() < deadline:
            started = sorted(marks.iterdir())
            if started:
                killed.append(started[0].name)
                time.sleep(0.2)  # mid-label: a tiny label takes about a second
                os.kill(int(started[0].name.split("-")[1]), signal.SIGKILL)
            time.sleep(0.01)

    # A class of this module travels to the workers by reference (they import tests.test_ray).
    monkeypatch.setattr(oracle_labels, "_label_spec", _Bound(str(marks)))
    killer = threading.Thread(target=kill_the_first_worker, daemon=True)
    killer.start()
    cache = tmp_path / "cache"
    labels = oracle_labels.label_objects(
        specs, cfg.env_kwargs(), workers=2, oracle_batch_size=cfg.oracle.batch_size,
        oracle=cfg.oracle.settings, cache_dir=cache, progress=False,
        executor=ExecutorSettings("ray", ray_address))
    killer.join()
    assert killed, "no label job started"
    starts = [p.name.split("-")[0] for p in marks.iterdir()]
    killed_spec = killed[0].split("-")[0]
    assert starts.count(killed_spec) == 2  # the killed task was retried once, in a new worker
    assert sorted(set(starts)) == sorted(s.content_hash() for s in specs)
    assert [strict_json(lab.to_dict()) for lab in labels] == expected  # all, and the same
    assert len(list(cache.glob("label-*.json"))) == len(specs)


class _Bound:
    """``_label_noting_the_pid`` bound to a folder, picklable by reference."""

    def __init__(self, marks: str) -> None:
        self.marks = marks

    def __call__(self, ctx, spec):
        return _label_noting_the_pid(self.marks, ctx, spec)


def _exit_on_one(job: int) -> int:
    if job == 1:
        os._exit(3)  # the worker process dies, on every try
    return job * 10


def test_a_job_that_kills_every_worker_is_reported_alone(ray_address):
    failed: list[int] = []
    out = map_jobs(_exit_on_one, [0, 1, 2, 3], progress=False, jobs_per_task=2,
                   executor=ExecutorSettings("ray", ray_address),
                   on_failure=lambda job, exc: failed.append(job) or -1)
    assert out == [0, -1, 20, 30] and failed == [1]
