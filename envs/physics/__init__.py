"""Physics backends of the two-palm rig, selected by name."""

from __future__ import annotations

from typing import Any

from softgrasp.envs.physics.base import GraspBackend, Sensors, SimulationDiverged

BACKENDS = ("bullet", "particles")

__all__ = [
    "BACKENDS",
    "GraspBackend",
    "Sensors",
    "SimulationDiverged",
    "backend_class",
    "backend_supports_batching",
    "make_backend",
]


def backend_class(name: str) -> type:
    """The class of backend ``name``, imported on first use: PyBullet is not loaded for a
    particle-only run, numba is not compiled for a PyBullet-only one."""
    if name == "bullet":
        from softgrasp.envs.physics.bullet.backend import BulletBackend

        return BulletBackend
    if name == "particles":
        from softgrasp.envs.physics.particles.backend import ParticleBackend

        return ParticleBackend
    raise ValueError(f"backend={name!r} is unknown; allowed: {BACKENDS}")


def backend_supports_batching(name: str) -> bool:
    """Whether backend ``name`` simulates more than one copy at once (``batch_size`` > 1)."""
    return bool(backend_class(name).supports_batching)


def make_backend(name: str, **kwargs: Any) -> GraspBackend:
    """``make_backend("bullet")`` or ``make_backend("particles", batch_size=8)``.

    Every backend takes ``batch_size``; one that does not batch refuses any but 1.
    """
    return backend_class(name)(**kwargs)
