"""Oracle labels: an object's probe observation linked to its minimum grasp force F*.

Phase I of the paper for one object: (a) record its dimensions and (b) its deformability —
the env's probe, exactly what a learner sees at run time — then (c) find the force needed
to grasp it by iterative lifting (``min_grasp_force``). Labels are computed in parallel
processes and cached on disk by the object's content hash and the physics settings.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.parallel import map_jobs
from envs.objects import ObjectSpec
from envs.physics import make_backend
from envs.procedures import OracleSettings, atomic_write_text, min_grasp_force
from envs.squeeze_lift import SqueezeLiftEnv


@dataclass(frozen=True)
class OracleLabel:
    """One object's probe observation and its oracle minimum grasp force."""

    spec: ObjectSpec
    observation: np.ndarray
    """The env's observation after the probe (float32, ``observation_names`` order)."""
    force_n: float
    """F*: the smallest squeeze force that lifted it (inf when none did)."""
    palm_travel_m: float
    """Each palm's travel at F*."""
    feasible: bool
    monotone: bool
    trials: int
    """How many grasp trials the search took."""
    probe: dict[str, Any] | None = None
    """The probe's points and fit quality (``reset``'s ``info["probe"]``)."""

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["spec"] = self.spec.to_dict()
        d["observation"] = [float(v) for v in self.observation]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> OracleLabel:
        return cls(**{**d, "spec": ObjectSpec.from_dict(d["spec"]),
                      "observation": np.asarray(d["observation"], dtype=np.float32)})


@dataclass(frozen=True)
class LabelJob:
    """What a worker needs to label one object (picklable)."""

    spec: ObjectSpec
    env_kwargs: dict[str, Any]
    oracle_batch_size: int
    oracle: OracleSettings
    cache_dir: str | None


def _job_cache(job: LabelJob) -> Path | None:
    if job.cache_dir is None:
        return None
    text = json.dumps({k: repr(v) for k, v in sorted(job.env_kwargs.items())}, sort_keys=True)
    # sha256, not hash(): Python salts str hashes per process, and workers must agree.
    digest = hashlib.sha256((text + repr(job.oracle)).encode()).hexdigest()[:16]
    return Path(job.cache_dir) / f"label-{job.spec.content_hash()}-{digest}.json"


def label_one(job: LabelJob) -> OracleLabel:
    """Probe the object in the env, then run the oracle on a (batched) backend."""
    cache = _job_cache(job)
    if cache is not None and cache.is_file():
        return OracleLabel.from_dict(json.loads(cache.read_text()))
    env = SqueezeLiftEnv(**job.env_kwargs)
    try:
        try:
            obs, info = env.reset(seed=0, options={"object": job.spec})
        except RuntimeError as exc:  # the probe diverged: no label, but say why
            return OracleLabel(job.spec, np.zeros(env.observation_space.shape, np.float32),
                               math.inf, 0.0, False, True, 0, {"error": str(exc)})
        kwargs = dict(env.backend_kwargs)
        if env.backend == "particles":
            kwargs["batch_size"] = job.oracle_batch_size
        rig = make_backend(env.backend, **kwargs)
        try:
            res = min_grasp_force(rig, job.spec, trial=env.trial_settings, settings=job.oracle)
        finally:
            rig.close()
    finally:
        env.close()
    label = OracleLabel(job.spec, obs, res.force_n, res.palm_travel_m if res.feasible else 0.0,
                        res.feasible, res.monotone, len(res.trials), info["probe"])
    if cache is not None:
        atomic_write_text(cache, json.dumps(label.to_dict(), default=float))
    return label


def label_objects(
    specs: Sequence[ObjectSpec],
    env_kwargs: dict[str, Any],
    workers: int = 1,
    oracle_batch_size: int = 1,
    oracle: OracleSettings | None = None,
    cache_dir: str | Path | None = None,
    progress: bool = True,
    desc: str = "oracle labels",
) -> list[OracleLabel]:
    """Label every spec, in ``workers`` processes, in input order, with a progress bar."""
    jobs = [LabelJob(s, dict(env_kwargs), oracle_batch_size, oracle or OracleSettings(),
                     None if cache_dir is None else str(cache_dir)) for s in specs]
    return map_jobs(label_one, jobs, workers, progress, desc)


def feasible(labels: Iterable[OracleLabel]) -> list[OracleLabel]:
    """Labels whose F* is finite (some force lifted the object without crushing it)."""
    return [lab for lab in labels if lab.feasible and math.isfinite(lab.force_n)]
