"""Ray Core tasks for :func:`softgrasp.envs.labels.parallel.map_jobs` (imported only when Ray is
chosen).

Done the way Ray's guides advise:

- **Tasks that are not tiny.** Several jobs make one task when jobs are many for the CPUs
  (:func:`auto_jobs_per_task`); Ray spends about a millisecond on each task
  (``benchmarks/bench_ray.py``), which a job of seconds (a label, a trial pass) dwarfs.
- **Shared objects once.** What every job of a map shares (the env arguments, the rig and
  oracle settings) is ``ray.put`` once and passed by reference; each task carries only
  its own jobs (an object spec, whose lattice is built where it runs).
- **Results as they finish.** ``ray.wait`` hands each task's results on the moment it ends
  (so the label cache fills as labels arrive), with a bounded number of tasks in flight, a
  tqdm bar, and the results returned in job order.
- **Failures are per task.** A task whose worker died (a crash, an OOM kill, a lost node)
  is retried by Ray (``max_retries``). An exception is not retried: the job functions
  report an object's own failure in their result (a label's reason, a ``diverged`` trial),
  so an exception that escapes one repeats on every try. A task that still fails is rerun
  job by job; a job that fails alone becomes ``on_failure(job, error)``. Nothing aborts the
  map, and nothing finished is lost.
"""

from __future__ import annotations

import logging
import math
import os
import shutil
import tempfile
import time
from collections import deque
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import ray
from ray.exceptions import RayError

from softgrasp.envs.labels.executors import NO_SHARED, ExecutorSettings
from softgrasp.envs.util.blas import BLAS_THREADS_VAR

if TYPE_CHECKING:  # parallel imports this module: its bar comes in as an argument
    from softgrasp.envs.labels.parallel import JobBar

J = TypeVar("J")
R = TypeVar("R")

LOG = logging.getLogger("softgrasp.ray")

MAX_RETRIES = 3
"""Retries of a task whose worker died (Ray's own default for tasks)."""
TASKS_PER_CPU = 4
"""Batches are sized for at least this many tasks per CPU: the last tasks to finish then
leave the other CPUs idle for a quarter of one CPU's share at most."""
MAX_JOBS_PER_TASK = 8
"""A task's results arrive together: more jobs per task delay the cache writes and the bar,
and a lost worker costs more work, for no gain once Ray's per-task overhead is hidden."""
IN_FLIGHT_PER_CPU = 2
"""Tasks submitted ahead per CPU: enough to keep every worker busy, few enough that a long
map does not fill the object store with pending arguments (Ray's 'limit pending tasks').
Twice the capacity waiting is also what makes an autoscaler add nodes."""
CPU_REFRESH_S = 5.0
"""How often the cluster's CPU count is asked again (nodes join an autoscaling cluster)."""
# Thread-count variables of the BLAS builds numpy and scipy ship (OpenBLAS reads the first
# set of OPENBLAS_NUM_THREADS, GOTO_NUM_THREADS, OMP_NUM_THREADS).
_BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS",
                     "MKL_NUM_THREADS")
# The rooms an editable checkout maps into the package (pyproject's package-dir).
_CHECKOUT_ROOMS = ("envs", "agents", "experiments", "configs")
_NOT_SHIPPED = shutil.ignore_patterns("__pycache__", "*.pyc", "*.pth")


def package_to_ship() -> Path:
    """The softgrasp package as one folder, as Ray's ``py_modules`` ships it to a cluster's
    workers: the installed package itself, or for an editable checkout (whose rooms are the
    card's top-level folders) a copy assembled in a temporary folder."""
    # This file is softgrasp/envs/labels/ray_jobs.py installed, envs/labels/ray_jobs.py in
    # a checkout beside softgrasp/.
    top = Path(__file__).resolve().parents[2]
    if (top / "__init__.py").is_file():
        return top
    pkg = top / "softgrasp"
    stage = Path(tempfile.mkdtemp(prefix="softgrasp-ray-")) / "softgrasp"
    shutil.copytree(pkg, stage, ignore=_NOT_SHIPPED)
    for room in _CHECKOUT_ROOMS:
        shutil.copytree(pkg.parent / room, stage / room, ignore=_NOT_SHIPPED)
    return stage


class JobsFailed(RuntimeError):
    """Jobs that failed alone on Ray (only raised when the caller gave no ``on_failure``)."""

    def __init__(self, failures: dict[int, BaseException]) -> None:
        self.failures = failures
        first = next(iter(failures.values()))
        super().__init__(f"{len(failures)} job(s) failed on Ray (indices {sorted(failures)});"
                         f" the first: {type(first).__name__}: {first}")


def connect(settings: ExecutorSettings, workers: int) -> int:
    """Join (or start) the Ray cluster of ``settings`` unless this process already has;
    return the cluster's CPU count.

    "local" starts an instance of ``workers`` CPUs; any other address joins a running
    cluster, whose workers get this process's softgrasp code (:func:`package_to_ship`). A
    ConnectionError
    (no cluster there) reaches the caller, which reports it as a user error.
    """
    if not ray.is_initialized():
        if settings.ray_address == "local":
            ray.init(address="local", num_cpus=workers, include_dashboard=False,
                     log_to_driver=False)
        else:
            env = {"py_modules": [str(package_to_ship())]}
            try:
                ray.init(address=settings.ray_address, runtime_env=env, log_to_driver=False)
            except ConnectionError as exc:
                raise ConnectionError(
                    f"ray_address={settings.ray_address!r}: {exc} Start a cluster (`ray start"
                    " --head`), pass its address, or use --ray-address local for a new"
                    " instance on this machine") from exc
        LOG.info("ray: %s, %d CPUs", settings.ray_address, _cluster_cpus())
    return _cluster_cpus()


def _cluster_cpus() -> int:
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def blas_thread_env() -> dict[str, str]:
    """The BLAS thread settings a local pool worker would have, for Ray's workers.

    Every process that imports ``envs`` pins BLAS to ``SOFTGRASP_BLAS_THREADS`` threads
    (default 1, ``envs/util/blas.py``); a local pool worker inherits that variable and Ray's do
    not, so it is passed on. With ``keep`` the BLAS variables decide: Ray sets
    OMP_NUM_THREADS=1 in its workers, while a local worker where none is set starts one
    OpenBLAS thread per CPU, and the thread count changes the order of BLAS reductions
    (measured: the probe's fit, 1e-14 relative). So they get the local count too.
    """
    env = {k: os.environ[k] for k in (*_BLAS_THREAD_VARS, BLAS_THREADS_VAR) if k in os.environ}
    env.setdefault("OMP_NUM_THREADS", str(len(os.sched_getaffinity(0))
                                          if hasattr(os, "sched_getaffinity")
                                          else os.cpu_count() or 1))
    return env


def auto_jobs_per_task(n_jobs: int, cpus: int) -> int:
    """Jobs in one task: ``TASKS_PER_CPU`` tasks per CPU, at most ``MAX_JOBS_PER_TASK``."""
    return max(1, min(MAX_JOBS_PER_TASK, math.ceil(n_jobs / (TASKS_PER_CPU * cpus))))


def run_batch(fn: Callable[..., Any], with_shared: bool, shared: Any,
              batch: Sequence[Any]) -> list[Any]:
    """A task's body: its jobs in order (``shared`` arrives resolved from the object store)."""
    if not with_shared:
        return [fn(job) for job in batch]
    return [fn(shared, job) for job in batch]


_REMOTE_BATCH = ray.remote(num_cpus=1, max_retries=MAX_RETRIES, retry_exceptions=False)(
    run_batch)


def map_on_ray(fn: Callable[..., R], jobs: Sequence[J], *, workers: int,
               make_bar: Callable[..., JobBar], settings: ExecutorSettings, shared: Any,
               jobs_per_task: int | None, on_result: Callable[[int, R], None] | None,
               on_failure: Callable[[J, BaseException], R] | None) -> list[R]:
    """:func:`softgrasp.envs.labels.parallel.map_jobs` on Ray (see the module docstring).
    ``make_bar(concurrency=, running=)``: the map's progress bar."""
    if not jobs:
        return []
    cpus = connect(settings, workers)
    size = jobs_per_task or auto_jobs_per_task(len(jobs), cpus)
    with_shared = shared is not NO_SHARED
    shared_ref = ray.put(shared) if with_shared else None  # once for the map, not per task
    queue = deque(list(range(i, min(i + size, len(jobs)))) for i in range(0, len(jobs), size))
    task = _REMOTE_BATCH.options(runtime_env={"env_vars": blas_thread_env()})
    pending: dict[ray.ObjectRef, list[int]] = {}
    out: list[Any] = [None] * len(jobs)
    failures: dict[int, BaseException] = {}
    # A worker's results arrive a task at a time: the remaining time shows once a task
    # per CPU could have ended. Ray's workers report no steps (no bar listens there).
    bar = make_bar(concurrency=cpus * size, running="in_flight")
    asked = time.monotonic()
    try:
        while queue or pending:
            if time.monotonic() - asked > CPU_REFRESH_S:
                cpus, asked = _cluster_cpus(), time.monotonic()
            while queue and len(pending) < IN_FLIGHT_PER_CPU * cpus:
                batch = queue.popleft()
                ref = task.remote(fn, with_shared, shared_ref, [jobs[i] for i in batch])
                pending[ref] = batch
            bar.set_in_flight(sum(map(len, pending.values())))
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            batch = pending.pop(ref)
            bar.set_in_flight(sum(map(len, pending.values())))
            try:
                results = ray.get(ref)
            except RayError as exc:
                if len(batch) > 1:  # alone, so that one bad job spares its batch-mates
                    LOG.warning("ray: a task of %d jobs failed (%s); rerunning them one by"
                                " one", len(batch), type(exc).__name__)
                    queue.extendleft([i] for i in reversed(batch))
                    continue
                LOG.warning("ray: job %d failed: %s", batch[0], _first_line(exc))
                if on_failure is None:
                    failures[batch[0]] = exc
                    bar.update()
                    continue
                results = [on_failure(jobs[batch[0]], exc)]
            for i, res in zip(batch, results, strict=True):
                out[i] = res
                if on_result is not None:
                    on_result(i, res)
            bar.update(len(batch))
    finally:
        bar.close()
        for ref in pending:  # stopped early (Ctrl-C): free the cluster of our tasks
            ray.cancel(ref)
    if failures:
        raise JobsFailed(failures)
    return out


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"
