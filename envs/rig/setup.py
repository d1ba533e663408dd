"""The two-palm rig as every consumer builds it: one setup object, one place that makes a
backend.

:class:`RigSetup` holds the backend's name and constructor arguments with the trial and
probe settings. The env, the oracle labels, the evaluation trials and the SB3 pre-fill all
get their backend from it (or from the env, which holds one), so none of them imports
``softgrasp.envs.physics`` or decides on its own whether a backend batches.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics import (
    BACKENDS,
    GraspBackend,
    SimulationDiverged,
    backend_supports_batching,
    check_backend_kwargs,
    make_backend,
)
from softgrasp.envs.rig.oracle import OracleResult, OracleSettings, min_grasp_force
from softgrasp.envs.rig.probes import ProbeSettings
from softgrasp.envs.rig.shake import ShakeResult, ShakeSettings, shake_after_trial
from softgrasp.envs.rig.trial import CONTROL_MODES, GraspOutcome, TrialSettings, grasp_trial
from softgrasp.envs.util import time_budget
from softgrasp.envs.util.validation import check_choice

__all__ = ["DEFAULT_BACKEND", "RigSetup", "SimulationDiverged"]

DEFAULT_BACKEND = "bullet"
"""The env's backend when none is named: the design card's PyBullet soft body."""

@dataclass(frozen=True)
class RigSetup:
    """Backend name and arguments, and the settings of the trial and the probe."""

    backend: str = DEFAULT_BACKEND
    """"bullet" (PyBullet soft body) or "particles" (the paper's particle system)."""
    backend_kwargs: dict[str, Any] = field(default_factory=dict)
    """Passed to the backend's constructor (never ``batch_size``: the setup chooses it)."""
    trial: TrialSettings = field(default_factory=TrialSettings)
    probe: ProbeSettings = field(default_factory=ProbeSettings)
    probe_backend_kwargs: dict[str, Any] | None = None
    """The probes' backend arguments where they differ from the trials' (a schedule's
    longer step: ``softgrasp.envs.schedule``); None: ``backend_kwargs``."""

    def __post_init__(self) -> None:
        check_choice("backend", self.backend, BACKENDS)
        for kwargs in (self.backend_kwargs, self.probe_backend_kwargs or {}):
            if "batch_size" in kwargs:
                raise ValueError("backend_kwargs must not set batch_size: RigSetup.make_backend"
                                 " chooses it (one copy per command where the backend batches)")
            check_backend_kwargs(self.backend, kwargs)

    @property
    def supports_batching(self) -> bool:
        """Whether one backend pass can try several commands (asked of the backend)."""
        return backend_supports_batching(self.backend)

    def make_backend(self, batch_size: int = 1, **extra: Any) -> GraspBackend:
        """A new backend; ``batch_size`` copies where it batches, else one (loop instead).
        Its steps stop at the open time budgets (:mod:`softgrasp.envs.rig.time_budget`)."""
        kwargs = {**self.backend_kwargs, **extra}
        if self.supports_batching:
            kwargs["batch_size"] = batch_size
        # Every backend checks the open time budgets at each step (rig/time_budget.py).
        return time_budget.guard(make_backend(self.backend, **kwargs))

    def make_probe_backend(self, **extra: Any) -> GraspBackend:
        """A new backend of one copy for the probes (``probe_backend_kwargs``)."""
        if self.probe_backend_kwargs is None:
            return self.make_backend(**extra)
        return replace(self, backend_kwargs=self.probe_backend_kwargs,
                       probe_backend_kwargs=None).make_backend(**extra)

    def cache_key(self) -> str:
        """Everything besides the object that changes a backend's results."""
        rig = self.make_backend()
        try:
            return rig.cache_key()
        finally:
            rig.close()

    def grasp_trials(self, spec: ObjectSpec, commands: Sequence[float],
                     control_mode: str = "force") -> list[GraspOutcome]:
        """One grasp trial per command: one batched pass where the backend batches."""
        check_choice("control_mode", control_mode, CONTROL_MODES)
        cmds = np.asarray(commands, dtype=float)
        if self.supports_batching:
            rig = self.make_backend(batch_size=len(cmds))
            try:
                outcomes = grasp_trial(rig, spec, cmds, control_mode, self.trial)
            finally:
                rig.close()
            if not _one_diverged_for_all(outcomes):
                return outcomes
        rig = self.make_backend()
        try:
            return [grasp_trial(rig, spec, c, control_mode, self.trial)[0] for c in cmds]
        finally:
            rig.close()

    def shake_trials(self, spec: ObjectSpec, commands: Sequence[float],
                     control_mode: str = "force", shake: ShakeSettings | None = None
                     ) -> tuple[list[GraspOutcome], list[ShakeResult]]:
        """:meth:`grasp_trials`, each followed by the shake test (``softgrasp.envs.rig.shake``)."""
        check_choice("control_mode", control_mode, CONTROL_MODES)
        cmds = np.asarray(commands, dtype=float)
        if self.supports_batching:
            rig = self.make_backend(batch_size=len(cmds))
            try:
                batched = shake_after_trial(rig, spec, cmds, control_mode, self.trial, shake)
            finally:
                rig.close()
            if not _one_diverged_for_all(batched[0]):
                return batched
        outcomes, shakes = [], []
        rig = self.make_backend()
        try:
            for c in cmds:
                (o,), (r,) = shake_after_trial(rig, spec, c, control_mode, self.trial, shake)
                outcomes.append(o)
                shakes.append(r)
        finally:
            rig.close()
        return outcomes, shakes

    def min_grasp_force(self, spec: ObjectSpec, settings: OracleSettings,
                        batch_size: int = 1, control_mode: str = "force",
                        start: float | None = None, speculate: bool = False) -> OracleResult:
        """The oracle's F* (or, in displacement mode, its smallest lifting travel from
        ``start``) on a backend of ``batch_size`` copies (where it batches).
        ``speculate``: a spare backend guesses the next trial on another core
        (``softgrasp.envs.rig.oracle_speculation``; batch size 1 only): the same result, sooner."""
        if speculate and (batch_size != 1 or not self.supports_batching):
            raise ValueError("speculate=True runs one trial per particle backend on each core:"
                             f" batch_size={batch_size} must be 1 and the backend"
                             f" 'particles', not {self.backend!r}")
        rig = self.make_backend(batch_size=batch_size)
        spare = self.make_backend(batch_size=1) if speculate else None
        try:
            return min_grasp_force(rig, spec, trial=self.trial, settings=settings,
                                   control_mode=control_mode, start=start, spare=spare)
        finally:
            rig.close()
            if spare is not None:
                spare.close()

    def ground_truth_deformability(self, spec: ObjectSpec) -> float:
        """D the probe should measure: the exact static stiffness of this backend's own
        spring network (the particle lattice's springs, ``softgrasp.envs.model.stiffness``; Bullet's
        tet-edge and bending links, ``softgrasp.envs.physics.bullet.stiffness``)."""
        lattice = discretize(spec)
        if self.backend == "particles":
            from softgrasp.envs.model.stiffness import static_stiffness_n_per_m

            return float(static_stiffness_n_per_m(lattice))
        from softgrasp.envs.physics.bullet.settings import BulletSettings
        from softgrasp.envs.physics.bullet.stiffness import bullet_static_stiffness_n_per_m

        settings = self.backend_kwargs.get("settings") or BulletSettings()
        return bullet_static_stiffness_n_per_m(lattice, settings.bending_fraction)


def _one_diverged_for_all(outcomes: Sequence[GraspOutcome]) -> bool:
    """Whether a batched pass of several commands diverged: the copy that blew up ends the
    pass for every copy, so each command is then tried alone and decides only its own
    outcome (a crushing command must not cost the gentle ones beside it their result)."""
    return len(outcomes) > 1 and any(o.diverged for o in outcomes)
