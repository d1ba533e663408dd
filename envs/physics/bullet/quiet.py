"""PyBullet without its banners: its C code writes to file descriptors 1 and 2, which
Python's ``sys.stdout`` and ``sys.stderr`` cannot catch.

Importing prints "pybullet build time: …" (stderr), connecting "argv[0]=" (stdout), every
``loadSoftBody`` "Nodes: … Links: …" (stdout). The import happens here, silenced; the
backend wraps the other calls in :func:`silence_stdout`.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def silence_stdout(stderr_too: bool = False) -> Iterator[None]:
    """Point file descriptor 1 (and 2 with ``stderr_too``) at /dev/null for the duration:
    C code's output too. Python exceptions still propagate after it."""
    fds = (1, 2) if stderr_too else (1,)
    sys.stdout.flush()
    sys.stderr.flush()
    libc = ctypes.CDLL(None)
    saved = [os.dup(fd) for fd in fds]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(null, fd)
        yield
    finally:
        libc.fflush(None)  # the C library buffers printf output when stdout is a pipe
        for fd, keep in zip(fds, saved, strict=True):
            os.dup2(keep, fd)
            os.close(keep)
        os.close(null)


with silence_stdout(stderr_too=True):  # the import prints "pybullet build time" on fd 2
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

__all__ = ["BulletClient", "pybullet", "silence_stdout"]
