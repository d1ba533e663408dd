"""Map a job function over jobs on an executor, results in job order, with a progress bar.

The local executor (the default) runs a spawn ``multiprocessing`` pool on this machine; the
Ray executor (:mod:`softgrasp.envs.labels.ray_jobs`, imported only when chosen) runs Ray Core
tasks. Both
hand each result to ``on_result`` the moment it arrives, whatever its place in the order, so
a caller that stores results there (the oracle label cache) keeps every finished one when a
run is stopped.

The bar (:class:`JobBar`) says what is under way before any job ends: with jobs of minutes
(labels), a plain bar sits at 0 and then extrapolates from the first arrival. It redraws its
elapsed time every ``TICK_S``, counts the jobs running and the steps they report
(:func:`report_step`, from this process's threads or the pool's workers), and shows a
remaining time only once as many jobs have ended as run at once: before that, the rate
would be the fastest job's alone, not the throughput of all.
"""

from __future__ import annotations

import functools
import multiprocessing as mp
import threading
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from softgrasp.envs.labels.executors import LOCAL, NO_SHARED, ExecutorSettings

J = TypeVar("J")
R = TypeVar("R")

TICK_S = 1.0
"""Seconds between redraws of a bar while no job ends (its elapsed time and steps)."""
# The slots of a tally: jobs begun, steps reported.
_BEGUN, _STEPS = 0, 1
# The bar this process's jobs report to, while a map with a bar runs (a pool worker gets
# its driver's at start); None: no bar listens, so the jobs report nothing.
_TALLY: Tally | None = None
# A bar's format until the remaining time means something: tqdm's, without it and the rate.
_NO_ETA = "{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}{postfix}]"


class Tally:
    """What the jobs of one map report to its bar: how many began, how many steps they did.

    Shared memory under a lock, so that the map's threads and its spawn workers add to one
    count: a worker gets it when it starts (shared memory passes to a process only then).
    """

    def __init__(self) -> None:
        self._counts = mp.get_context("spawn").Array("q", 2)

    def add(self, slot: int, k: int = 1) -> None:
        with self._counts.get_lock():
            self._counts[slot] += k

    def read(self) -> tuple[int, int]:
        """(jobs begun, steps reported)."""
        with self._counts.get_lock():
            return self._counts[_BEGUN], self._counts[_STEPS]


def _listen(tally: Tally | None) -> None:
    """A pool worker's initializer: report to the driver's bar (or, None, to none)."""
    global _TALLY  # noqa: PLW0603 - one bar per process, set while its map runs
    _TALLY = tally


def reporting() -> bool:
    """Whether a bar listens to this process's jobs (so that reporting is worth its cost)."""
    return _TALLY is not None


def report_step(k: int = 1) -> None:
    """``k`` steps of the running job done (e.g. an oracle's grasp trials), shown on the bar
    of the map that runs it; nothing when no bar listens (``progress=False``, Ray)."""
    if _TALLY is not None:
        _TALLY.add(_STEPS, k)


def report_begun() -> None:
    """A job begins (the local maps call it; a caller that runs jobs itself does too)."""
    if _TALLY is not None:
        _TALLY.add(_BEGUN)


class JobBar:
    """A tqdm bar over the jobs of one map (module docstring), the listener of this
    process's :func:`report_step` while it is open; ``disable``: no bar, no listener,
    no thread.

    ``concurrency``: how many jobs run at once; the remaining time shows once that many
    ended. ``step_unit``: the steps' name on the bar (None: the jobs report none).
    ``running``: the name of the jobs under way (Ray's may wait in its queue).
    """

    def __init__(self, total: int, desc: str = "", unit: str = "obj", *, disable: bool = False,
                 concurrency: int = 1, step_unit: str | None = None,
                 running: str = "running") -> None:
        from tqdm.auto import tqdm

        self.tally = None if disable else Tally()
        self._gate = max(1, min(concurrency, total))
        self._unit, self._step_unit, self._running_word = unit, step_unit, running
        self._in_flight: int | None = None
        self._lock = threading.Lock()
        # smoothing=0: the remaining time from the mean rate since the start, the throughput
        # of all the jobs at once; tqdm's moving average would follow single arrivals.
        self._bar = tqdm(total=total, desc=desc, disable=disable, unit=unit, smoothing=0,
                         bar_format=_NO_ETA, postfix=self.postfix(0))
        self._stop = threading.Event()
        self._ticker: threading.Thread | None = None
        self._outer: Tally | None = None
        if self.tally is not None:
            global _TALLY  # noqa: PLW0603 - see _listen
            self._outer, _TALLY = _TALLY, self.tally
            self._ticker = threading.Thread(target=self._tick, daemon=True, name="job-bar")
            self._ticker.start()

    def update(self, k: int = 1) -> None:
        """``k`` jobs ended."""
        with self._lock:
            if self.tally is None:  # disabled: tqdm keeps no format
                self._bar.update(k)
                return
            n = int(self._bar.n) + k
            if n >= self._gate:
                self._bar.bar_format = None  # tqdm's own: elapsed<remaining, rate
            # The text first: tqdm's update draws the bar with the text it holds.
            self._bar.set_postfix_str(self.postfix(n), refresh=False)
            self._bar.update(k)

    def set_in_flight(self, k: int) -> None:
        """The jobs under way, when the driver knows them (Ray: its pending tasks' jobs)."""
        self._in_flight = k

    def postfix(self, n: int) -> str:
        """The bar's text after the time, ``n`` jobs ended: the jobs under way, the steps,
        when the remaining time will show."""
        if self.tally is None:
            return ""
        begun, steps = self.tally.read()
        under_way = self._in_flight if self._in_flight is not None else max(0, begun - n)
        parts = [f"{self._running_word}={under_way}"]
        if self._step_unit is not None:
            parts.append(f"{self._step_unit}={steps}")
        if n < self._gate:
            parts.append(f"eta=after {self._gate} {self._unit}")
        return ", ".join(parts)  # tqdm's own form of the text, name=value

    def refresh(self) -> None:
        """Redraw now (the bar redraws itself every ``TICK_S``)."""
        if self.tally is not None:
            with self._lock:
                self._bar.set_postfix_str(self.postfix(int(self._bar.n)), refresh=False)
                self._bar.refresh()

    def _tick(self) -> None:
        while not self._stop.wait(TICK_S):
            self.refresh()

    def close(self) -> None:
        if self._ticker is not None:
            self._stop.set()
            self._ticker.join()
            self._ticker = None
            global _TALLY  # noqa: PLW0603 - see _listen
            _TALLY = self._outer
        self._bar.close()

    def __enter__(self) -> JobBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def map_jobs(fn: Callable[..., R], jobs: Sequence[J], workers: int = 1, progress: bool = True,
             desc: str = "", unit: str = "obj", *, executor: ExecutorSettings = LOCAL,
             shared: Any = NO_SHARED, jobs_per_task: int | None = None,
             on_result: Callable[[int, R], None] | None = None,
             on_failure: Callable[[J, BaseException], R] | None = None,
             step_unit: str | None = None) -> list[R]:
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
    ``step_unit``: the name of the steps the jobs report (:func:`report_step`) on the bar.
    """
    if executor.kind == "ray":
        from softgrasp.envs.labels.ray_jobs import map_on_ray

        return map_on_ray(fn, jobs, workers=workers,
                          make_bar=functools.partial(JobBar, len(jobs), desc, unit,
                                                     disable=not progress),
                          settings=executor, shared=shared, jobs_per_task=jobs_per_task,
                          on_result=on_result, on_failure=on_failure)
    return _map_local(fn if shared is NO_SHARED else functools.partial(fn, shared), jobs,
                      workers, progress, desc, unit, on_result, step_unit)


def _indexed(fn: Callable[[J], R], item: tuple[int, J]) -> tuple[int, R]:
    report_begun()
    return item[0], fn(item[1])


def _map_local(fn: Callable[[J], R], jobs: Sequence[J], workers: int, progress: bool,
               desc: str, unit: str, on_result: Callable[[int, R], None] | None,
               step_unit: str | None) -> list[R]:
    out: list[Any] = [None] * len(jobs)
    with JobBar(len(jobs), desc, unit, disable=not progress, concurrency=max(1, workers),
                step_unit=step_unit) as bar:
        if workers <= 1:
            results = (_indexed(fn, item) for item in enumerate(jobs))
            for i, res in results:
                out[i] = res
                if on_result is not None:
                    on_result(i, res)
                bar.update()
        else:
            with mp.get_context("spawn").Pool(workers, initializer=_listen,
                                              initargs=(bar.tally,)) as pool:
                # Unordered: a job done early is handed on at once, not after its elders.
                for i, res in pool.imap_unordered(functools.partial(_indexed, fn),
                                                  enumerate(jobs)):
                    out[i] = res
                    if on_result is not None:
                        on_result(i, res)
                    bar.update()
    return out


def start_executor(executor: ExecutorSettings, workers: int) -> ExecutorSettings:
    """Join or start the Ray cluster now (a command's first step), so that a wrong address
    fails before any work: ``ConnectionError`` when no cluster is there. Nothing to do for
    the local executor."""
    if executor.kind == "ray":
        from softgrasp.envs.labels.ray_jobs import connect

        connect(executor, workers)
    return executor
