"""Map a job function over jobs in worker processes, in order, with a progress bar."""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from typing import TypeVar

J = TypeVar("J")
R = TypeVar("R")


def map_jobs(fn: Callable[[J], R], jobs: Sequence[J], workers: int = 1, progress: bool = True,
             desc: str = "", unit: str = "obj") -> list[R]:
    """``[fn(j) for j in jobs]``, in ``workers`` processes when more than one.

    Workers start with "spawn": PyBullet clients and numba's compiled state must not be
    forked from a parent that holds them.
    """
    from tqdm.auto import tqdm

    bar = tqdm(total=len(jobs), desc=desc, disable=not progress, unit=unit)
    out: list[R] = []
    try:
        if workers <= 1:
            for job in jobs:
                out.append(fn(job))
                bar.update()
        else:
            with mp.get_context("spawn").Pool(workers) as pool:
                for res in pool.imap(fn, jobs):
                    out.append(res)
                    bar.update()
    finally:
        bar.close()
    return out
