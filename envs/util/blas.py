"""One BLAS thread per process, set when ``envs`` is imported.

Why: numpy's and scipy's OpenBLAS start one thread per core, and after a call large enough
to use them (the lattice's stiffness eigenvalues, ``particle_settings.derive``) those
threads keep spinning on the other cores, taking the core that a second worker process or
a lockstep thread would have used (docs/speed.md, 'BLAS threads'). And the thread count
changes the order of BLAS's sums, so the last digits of the probe, the time step and
everything after them depended on the machine's core count; with one thread they do not.

``SOFTGRASP_BLAS_THREADS`` sets another count (an integer >= 1), or ``keep`` leaves BLAS
as it was. The limit is process-wide (``threadpoolctl``): it also applies to the user's
own numpy work in a process that imports ``envs``.
"""

from __future__ import annotations

import os

from threadpoolctl import threadpool_limits

BLAS_THREADS_VAR = "SOFTGRASP_BLAS_THREADS"
DEFAULT_BLAS_THREADS = 1
KEEP = "keep"


def blas_threads_setting(environ: dict[str, str] | None = None) -> int | None:
    """The BLAS thread count ``SOFTGRASP_BLAS_THREADS`` asks for (None: ``keep``)."""
    raw = (os.environ if environ is None else environ).get(BLAS_THREADS_VAR)
    if raw is None:
        return DEFAULT_BLAS_THREADS
    if raw.strip().lower() == KEEP:
        return None
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"{BLAS_THREADS_VAR}={raw!r}: an integer >= 1, or {KEEP!r} to leave"
                         " BLAS's threads as they are")
    return n


def pin_blas_threads() -> int | None:
    """Limit every loaded BLAS to :func:`blas_threads_setting` threads; return the count."""
    n = blas_threads_setting()
    if n is not None:
        threadpool_limits(limits=n, user_api="blas")
    return n
