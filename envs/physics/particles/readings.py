"""What a :class:`~softgrasp.envs.physics.particles.backend.ParticleBackend` reads from
its state: the sensors, the particles' positions and velocities, energies and the permanent
strain of yielded springs."""

from __future__ import annotations

import numpy as np

from softgrasp.envs.model.generic.spring_laws import permanent_strain
from softgrasp.envs.model.stiffness import spring_energy_j
from softgrasp.envs.physics.base import Sensors


class ParticleReadings:
    """The reading half of ``ParticleBackend`` (its state arrays are set at reset)."""

    def sensors(self) -> Sensors:
        """The present readings of every copy (:class:`softgrasp.envs.physics.base.Sensors`)."""
        self._require_reset()
        pos = self._state.pos
        low = pos.min(axis=1)  # (3, B); its z row is the lowest point (min is exact)
        return Sensors(
            time_s=self.time_s,
            palm_force_n=self._sensing.palm_f_filt.T.copy(),
            palm_x_m=self._palms.palm_x.T.copy(),
            lift_z_m=self._lift.lift_z.copy(),
            lowest_z_m=low[2].copy(),
            centroid_m=pos.mean(axis=1).T.copy(),
            bbox_min_m=low.T.copy(),
            bbox_max_m=pos.max(axis=1).T.copy(),
            ground_force_n=self._sensing.ground_f_filt.copy(),
        )

    def positions_m(self) -> np.ndarray:
        """(B, N, 3) particle positions, m (a copy)."""
        self._require_reset()
        return np.ascontiguousarray(self._state.pos.transpose(2, 1, 0))

    def velocities_m_s(self) -> np.ndarray:
        """(B, N, 3) particle velocities, m/s (a copy)."""
        self._require_reset()
        return np.ascontiguousarray(self._state.vel.transpose(2, 1, 0))

    def kinetic_energy_j(self) -> np.ndarray:
        """(B,) kinetic energy of the particles, J."""
        self._require_reset()
        if self.lattice.particle_masses_kg is None:  # the one-mass sum, as it always was
            return 0.5 * self.lattice.particle_mass_kg * (self._state.vel**2).sum(axis=(0, 1))
        return 0.5 * np.einsum("n,cnb->b", self.lattice.particle_masses_kg, self._state.vel**2)

    def spring_energy_j(self) -> np.ndarray:
        """(B,) elastic energy stored in the springs, sum of k (|d| - l0)^2 / 2, J."""
        return spring_energy_j(self.lattice, self.positions_m())

    def permanent_strain(self) -> np.ndarray:
        """(B,) the largest plastic change of a spring's rest length over that rest length
        (0 for an object that does not yield: ``envs/model/generic/spring_laws.py``)."""
        self._require_reset()
        return permanent_strain(self._springs.rest, self._springs.plastic)
