"""Where parallel jobs run: a local process pool (the default) or Ray Core tasks.

This module only names and checks the choice; it never imports Ray, so the default needs
no Ray installed. :func:`softgrasp.envs.labels.parallel.map_jobs` runs the jobs, and imports
:mod:`softgrasp.envs.labels.ray_jobs` (and with it Ray) only for ``kind="ray"``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from softgrasp.envs.util.validation import check_choice

EXECUTORS = ("local", "ray")
DEFAULT_EXECUTOR = "local"
DEFAULT_RAY_ADDRESS = "auto"
# ray.init's own words: "auto" joins a running cluster (RAY_ADDRESS, or the one `ray start`
# runs on this machine) and fails when there is none; "local" starts a new instance.
RAY_ADDRESS_WORDS = ("auto", "local")
RAY_CLIENT_SCHEME = "ray://"
_HOST_PORT = re.compile(r"^[A-Za-z0-9_.\-]+:[0-9]{1,5}$")

NO_SHARED: Any = object()
"""``map_jobs``'s default ``shared``: ``fn`` takes the job alone (on either executor)."""


def check_ray_address(address: str) -> None:
    """Refuse anything ray.init would not take as an address, naming what it would."""
    body = address[len(RAY_CLIENT_SCHEME):] if address.startswith(RAY_CLIENT_SCHEME) else None
    if address in RAY_ADDRESS_WORDS or _HOST_PORT.match(body if body is not None else address):
        return
    raise ValueError(f"ray_address={address!r} is not a Ray address; allowed: 'auto' (a running"
                     " cluster), 'local' (a new instance on this machine), HOST:PORT (a"
                     " cluster's GCS) or ray://HOST:PORT (Ray Client, a remote cluster)")


@dataclass(frozen=True)
class ExecutorSettings:
    """Which executor runs a command's parallel jobs (oracle labels, evaluation trials)."""

    kind: str = DEFAULT_EXECUTOR
    """"local": ``workers`` spawned processes on this machine; "ray": Ray Core tasks, one
    CPU each, on the cluster at ``ray_address``."""
    ray_address: str = DEFAULT_RAY_ADDRESS
    """Passed to ``ray.init``: "auto", "local" (a new instance of ``workers`` CPUs),
    HOST:PORT or ray://HOST:PORT (see docs/ray.md). Ignored by the local executor."""

    def __post_init__(self) -> None:
        check_choice("executor", self.kind, EXECUTORS)
        check_ray_address(self.ray_address)


LOCAL = ExecutorSettings()
