"""The backends one SqueezeLift env holds, made on first use: the trials' (also the
renderer's), the probes' where the schedule gives them another step
(``softgrasp.envs.schedule``), and the damping probe's spare with ``parallel_probes``; with
the lattice of the current object, built once for all of them."""

from __future__ import annotations

from typing import Any

from softgrasp.envs.model.lattice import Lattice, discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics import GraspBackend
from softgrasp.envs.physics.ragged import in_lockstep
from softgrasp.envs.rig.setup import RigSetup


class RigBackends:
    """Backends of one env, built from its ``RigSetup`` (closed by :meth:`close`)."""

    def __init__(self, setup: RigSetup, parallel_probes: bool = False,
                 **extra: Any) -> None:
        self.setup, self.parallel_probes, self._extra = setup, parallel_probes, extra
        self._trial: GraspBackend | None = None
        self._probe: GraspBackend | None = None
        self._spare: GraspBackend | None = None
        self._lattice: Lattice | None = None

    def trial(self) -> GraspBackend:
        """The grasp trials' backend (``extra``: its constructor's, e.g. PyBullet's GUI)."""
        if self._trial is None:
            self._trial = self.setup.make_backend(**self._extra)
        return self._trial

    def probe(self) -> GraspBackend:
        """The probes' backend: the trials' own unless the schedule gives them another step."""
        if self.setup.probe_backend_kwargs is None:
            return self.trial()
        if self._probe is None:
            self._probe = self.setup.make_probe_backend()
        return self._probe

    def spare(self) -> GraspBackend | None:
        """The damping probe's own backend with ``parallel_probes`` (None inside a lockstep
        pass: its procedures already share the cores)."""
        if not self.parallel_probes or in_lockstep():
            return None
        if self._spare is None:
            self._spare = self.setup.make_probe_backend()
        return self._spare

    def lattice_of(self, spec: ObjectSpec) -> Lattice:
        """The lattice of ``spec``, built once for every backend here."""
        if self._lattice is None or self._lattice.spec != spec:
            self._lattice = discretize(spec)
        return self._lattice

    def close(self) -> None:
        for rig in (self._trial, self._probe, self._spare):
            if rig is not None:
                rig.close()
        self._trial = self._probe = self._spare = None
