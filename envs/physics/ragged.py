"""Many particle systems in one kernel call: objects of any shape and size, or the copies
of one batch split in chunks, stepped side by side on every core numba has.

A *job* is the plain argument tuple of one :func:`particle_kernel.run_steps` call (its
nine groups, :func:`particle_kernel.plain`): its own particles, springs, contacts, palms
and clock, so the objects of one pass need share nothing, neither lattice nor time step
nor step count. :func:`run_jobs` runs a tuple of jobs on a pool of threads (the kernel
releases the GIL).
Each job is stepped by the very ``run_steps`` code a lone call runs, on its own arrays,
so each object's arithmetic is unchanged, bit for bit: the parallelism is over whole
objects (or whole copies), never inside a sum.

:func:`split_copies` cuts one batch's arrays into contiguous chunks of copies (jobs) and
:func:`merge_copies` writes them back: how :class:`ParticleBackend` uses two cores on one
object. Chunks keep at least ``SIMD_MIN_BATCH`` copies, so a chunk takes the same
spring loop the whole batch would (the two loops round differently).

:func:`lockstep_map` runs many *procedures* (a probe, an oracle search, an env episode:
plain Python written for one backend) so that their kernel calls meet in passes: each
procedure runs in its own thread, and every ``ParticleBackend`` step it asks for waits
until every live procedure has asked for one; then all of them run as one
:func:`run_jobs` pass. The procedures stay exactly what they are alone (their own
commands, durations, time steps, decisions), so their results are those of a lone run
bit for bit, while the stepping of different objects is shared out over the cores.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TypeVar

import numba
import numpy as np

from softgrasp.envs.physics.particles import kernel

T = TypeVar("T")
R = TypeVar("R")
# The groups of a job (``RUN_STEPS_ARGS`` order) whose arrays carry the copy axis last.
_GROUPS = tuple(kernel.RUN_STEPS_ARGS)


_POOL: ThreadPoolExecutor | None = None


def _pool() -> ThreadPoolExecutor:
    global _POOL  # noqa: PLW0603 - one pool per process, made on first use
    if _POOL is None:
        _POOL = ThreadPoolExecutor(max_workers=numba.config.NUMBA_NUM_THREADS,
                                   thread_name_prefix="particle-jobs")
    return _POOL


@dataclass(frozen=True)
class Call:
    """A job that is another kernel than ``run_steps`` (one that releases the GIL and
    returns ``run_steps``'s four results): ``fn(*args)``, e.g. a gap schedule
    (``softgrasp.envs.physics.particles.gap_schedule``)."""

    fn: Callable
    args: tuple


def _execute(job: tuple | Call) -> tuple:
    return job.fn(*job.args) if isinstance(job, Call) else kernel.run_steps(*job)


def run_jobs(jobs: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Run every job (plain ``run_steps`` argument tuples, or :class:`Call`); return
    ``run_steps``'s four results per job as arrays (steps done, divergence code, copy,
    value).

    The kernels release the GIL, so the jobs run in parallel on a pool of
    ``NUMBA_NUM_THREADS`` threads (one job runs here, without the pool).
    """
    if len(jobs) == 1:
        results = [_execute(jobs[0])]
    else:
        results = list(_pool().map(_execute, jobs))
    done, code, copy, value = zip(*results, strict=True) if results else ((), (), (), ())
    return (np.asarray(done, dtype=np.int64), np.asarray(code, dtype=np.int64),
            np.asarray(copy, dtype=np.int64), np.asarray(value, dtype=float))


def chunk_bounds(n_copies: int, n_chunks: int) -> list[tuple[int, int]]:
    """[start, stop) of up to ``n_chunks`` contiguous chunks of copies, each with at least
    ``SIMD_MIN_BATCH`` copies (one chunk, the whole batch, when there are too few)."""
    n_chunks = max(1, min(n_chunks, n_copies // kernel.SIMD_MIN_BATCH))
    edges = np.linspace(0, n_copies, n_chunks + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def _cut(value, start: int, stop: int):
    """The chunk [start, stop) of one field: arrays by their last (copy) axis, as a new
    contiguous array; scalars as they are. Fields without a copy axis (the springs'
    indices, rest lengths and scratch) are shared or, for scratch, sized per chunk."""
    if isinstance(value, np.ndarray):
        return np.ascontiguousarray(value[..., start:stop])
    return value


def split_copies(job: tuple, bounds: list[tuple[int, int]]) -> tuple:
    """One job per chunk of copies: every per-copy array cut along its last axis."""
    out = []
    for start, stop in bounds:
        groups = []
        for name, group in zip(_GROUPS, job, strict=True):
            if name == "springs":
                si, sj, rest, k, mu, tmp, knee, k_extra, yield_len, plastic = group
                groups.append((si, sj, rest, k, mu, np.zeros((3, stop - start)), knee, k_extra,
                               yield_len, _cut(plastic, start, stop)))
            elif name in ("state", "anchors", "palms", "lift", "sensing"):
                groups.append(tuple(_cut(v, start, stop) for v in group))
            else:
                groups.append(group)
        out.append(tuple(groups))
    return tuple(out)


def merge_copies(job: tuple, chunks: tuple, bounds: list[tuple[int, int]]) -> None:
    """Write each chunk's per-copy arrays back into ``job``'s (in place)."""
    for chunk, (start, stop) in zip(chunks, bounds, strict=True):
        for name, whole, part in zip(_GROUPS, job, chunk, strict=True):
            if name in ("state", "anchors", "palms", "lift", "sensing"):
                for w, p in zip(whole, part, strict=True):
                    if isinstance(w, np.ndarray):
                        w[..., start:stop] = p
            elif name == "springs":  # the plastic rest-length changes, per copy
                whole[-1][..., start:stop] = part[-1]


def combine(done: np.ndarray, code: np.ndarray, copy: np.ndarray, value: np.ndarray,
            bounds: list[tuple[int, int]]) -> tuple[int, int, int, float]:
    """The one result a lone ``run_steps`` call on the whole batch returns: the earliest
    divergence (lowest copy among those of that step), else all steps done."""
    best = None
    for i, (start, _) in enumerate(bounds):
        if code[i] != 0:
            key = (int(done[i]), start + int(copy[i]))
            if best is None or key < best[0]:
                best = (key, int(code[i]), float(value[i]))
    if best is None:
        return int(done[0]), 0, -1, 0.0
    (step, b), c, v = best
    return step, c, b, v


def run(job: tuple | Call, bounds: list[tuple[int, int]]) -> tuple[int, int, int, float]:
    """Step one backend's job: inside :func:`lockstep_map`, in the next shared pass;
    else alone, split in ``bounds`` chunks of copies when there are several (a
    :class:`Call` runs whole)."""
    lockstep = getattr(_LOCAL, "lockstep", None)
    if lockstep is not None:
        return lockstep.submit(job)
    if isinstance(job, Call):
        return job.fn(*job.args)
    if len(bounds) == 1:
        return kernel.run_steps(*job)
    parts = split_copies(job, bounds)
    results = run_jobs(parts)
    merge_copies(job, parts, bounds)
    return combine(*results, bounds)


_LOCAL = threading.local()


def in_lockstep() -> bool:
    """Whether this thread runs a procedure of a :func:`lockstep_map`."""
    return getattr(_LOCAL, "lockstep", None) is not None


def beside(main: Callable[[], R], other: Callable[[], T] | None) -> tuple[R, T | None]:
    """``(main(), other())``, ``other`` on a second thread while ``main`` runs on this one:
    each steps its own backend, and the kernel releases the GIL, so they share two cores.
    ``other`` is joined even when ``main`` raises; None runs ``main`` alone."""
    if other is None:
        return main(), None
    with ThreadPoolExecutor(1, thread_name_prefix="beside") as pool:
        second = pool.submit(other)
        try:
            first = main()
        finally:
            result = second.result()
    return first, result


class _Lockstep:
    """The meeting point of the procedures of one :func:`lockstep_map`."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.pending: list[list] = []
        self.live = 0

    def submit(self, job: tuple) -> tuple[int, int, int, float]:
        slot = [job, threading.Event(), None]
        with self.cond:
            self.pending.append(slot)
            self.cond.notify_all()
        slot[1].wait()
        return slot[2]

    def serve(self) -> bool:
        """Wait until every live procedure waits on a step (or none is left); run that
        pass. False when no procedure is live."""
        with self.cond:
            self.cond.wait_for(lambda: len(self.pending) >= self.live)
            batch, self.pending = self.pending, []
            if not batch:
                return False
        done, code, copy, value = run_jobs(tuple(slot[0] for slot in batch))
        for i, slot in enumerate(batch):
            slot[2] = (int(done[i]), int(code[i]), int(copy[i]), float(value[i]))
            slot[1].set()
        return True


def lockstep_map(fn: Callable[[T], R], items: Iterable[T], width: int = 8,
                 on_result: Callable[[int, R], None] | None = None) -> list[R]:
    """``[fn(item) for item in items]``, up to ``width`` at a time in lockstep (module
    docstring), in order. ``on_result(index, result)`` is called as each one ends (a
    progress bar). The first exception any call raised is raised once all have ended."""
    todo = list(items)
    results: list = [None] * len(todo)
    errors: list[BaseException | None] = [None] * len(todo)
    hub = _Lockstep()

    def body(index: int) -> None:
        _LOCAL.lockstep = hub
        try:
            results[index] = fn(todo[index])
        except BaseException as exc:  # noqa: BLE001 - handed to the caller below
            errors[index] = exc
        finally:
            _LOCAL.lockstep = None
            with hub.cond:
                hub.live -= 1
                finished.append(index)
                hub.cond.notify_all()

    finished: list[int] = []
    started = 0
    threads = []
    while started < len(todo) or hub.live > 0:
        with hub.cond:
            while started < len(todo) and hub.live < width:
                hub.live += 1
                t = threading.Thread(target=body, args=(started,), daemon=True)
                threads.append(t)
                t.start()
                started += 1
        hub.serve()
        with hub.cond:
            ended, finished[:] = list(finished), []
        for index in ended:
            if on_result is not None and errors[index] is None:
                on_result(index, results[index])
    for t in threads:
        t.join()
    for exc in errors:
        if exc is not None:
            raise exc
    return results
