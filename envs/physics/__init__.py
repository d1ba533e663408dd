"""Physics backends of the two-palm rig, selected by name."""

from __future__ import annotations

from typing import Any

from envs.physics.base import GraspBackend, Sensors, SimulationDiverged

BACKENDS = ("bullet", "particles")

__all__ = ["BACKENDS", "GraspBackend", "Sensors", "SimulationDiverged", "make_backend"]


def make_backend(name: str, **kwargs: Any) -> GraspBackend:
    """``make_backend("bullet")`` or ``make_backend("particles", batch_size=8)``.

    Backends import lazily: PyBullet is not loaded for a particle-only run, numba is not
    compiled for a PyBullet-only one.
    """
    if name == "bullet":
        from envs.physics.bullet import BulletBackend

        return BulletBackend(**kwargs)
    if name == "particles":
        from envs.physics.particles import ParticleBackend

        return ParticleBackend(**kwargs)
    raise ValueError(f"backend={name!r} is unknown; allowed: {BACKENDS}")
