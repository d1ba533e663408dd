"""Map a job function over jobs on an executor, results in job order, with a progress bar.

The local executor (the default) runs a spawn ``multiprocessing`` pool on this machine; the
Ray executor (:mod:`softgrasp.envs.labels.ray_jobs`, imported only when chosen) runs Ray Core
tasks. Both
hand each result to ``on_result`` the moment it arrives, whatever its place in the order, so
a caller that stores results there (the oracle label cache) keeps every finished one when a
run is stopped.
"""

from __future__ import annotations

import functools
import multiprocessing as mp
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from softgrasp.envs.labels.executors import LOCAL, NO_SHARED, ExecutorSettings

J = TypeVar("J")
R = TypeVar("R")


def map_jobs(fn: Callable[..., R], jobs: Sequence[J], workers: int = 1, progress: bool = True,
             desc: str = "", unit: str = "obj", *, executor: ExecutorSettings = LOCAL,
             shared: Any = NO_SHARED, jobs_per_task: int | None = None,
             on_result: Callable[[int, R], None] | None = None,
             on_failure: Callable[[J, BaseException], R] | None = None) -> list[R]:
    """``[fn(j) for j in jobs]`` (``fn(shared, j)`` when ``shared`` is given), in order.

    Local: in ``workers`` processes when more than one. Workers start with "spawn": PyBullet
    clients and numba's compiled state must not be forked from a parent that holds them.
    An exception in ``fn`` stops the map, as it always did there.

    Ray: ``shared`` goes to the object store once; ``jobs_per_task`` jobs make one task
    (None: chosen from the job count and the cluster's CPUs); a lost worker's task is
    retried, and a task that still fails is rerun job by job, each job that fails alone
    becoming ``on_failure(job, error)`` (or, without it, an error raised after every other
    job finished). See :func:`softgrasp.envs.labels.ray_jobs.map_on_ray`.

    ``on_result(index, result)`` is called in the driver as each result arrives.
    """
    if executor.kind == "ray":
        from softgrasp.envs.labels.ray_jobs import map_on_ray

        return map_on_ray(fn, jobs, workers=workers, progress=progress, desc=desc, unit=unit,
                          settings=executor, shared=shared, jobs_per_task=jobs_per_task,
                          on_result=on_result, on_failure=on_failure)
    return _map_local(fn if shared is NO_SHARED else functools.partial(fn, shared), jobs,
                      workers, progress, desc, unit, on_result)


def _indexed(fn: Callable[[J], R], item: tuple[int, J]) -> tuple[int, R]:
    return item[0], fn(item[1])


def _map_local(fn: Callable[[J], R], jobs: Sequence[J], workers: int, progress: bool,
               desc: str, unit: str, on_result: Callable[[int, R], None] | None) -> list[R]:
    from tqdm.auto import tqdm

    bar = tqdm(total=len(jobs), desc=desc, disable=not progress, unit=unit)
    out: list[Any] = [None] * len(jobs)
    try:
        if workers <= 1:
            results = (_indexed(fn, item) for item in enumerate(jobs))
            for i, res in results:
                out[i] = res
                if on_result is not None:
                    on_result(i, res)
                bar.update()
        else:
            with mp.get_context("spawn").Pool(workers) as pool:
                # Unordered: a job done early is handed on at once, not after its elders.
                for i, res in pool.imap_unordered(functools.partial(_indexed, fn),
                                                  enumerate(jobs)):
                    out[i] = res
                    if on_result is not None:
                        on_result(i, res)
                    bar.update()
    finally:
        bar.close()
    return out


def start_executor(executor: ExecutorSettings, workers: int) -> ExecutorSettings:
    """Join or start the Ray cluster now (a command's first step), so that a wrong address
    fails before any work: ``ConnectionError`` when no cluster is there. Nothing to do for
    the local executor."""
    if executor.kind == "ray":
        from softgrasp.envs.labels.ray_jobs import connect

        connect(executor, workers)
    return executor
