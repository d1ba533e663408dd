"""A quasi-static analytic rig: the procedures' logic checked against closed-form truth.

The object is one linear spring of stiffness D between the palms and a rigid body for the
lift: it rises with the palms while Coulomb friction 2·mu·F covers m·(g + a(t)), and drops
to the ground the first moment it does not. A damper c acts on the gap's rate of change.
This is a test double for ``GraspBackend``, not a physics backend.
"""

from __future__ import annotations

import numpy as np

from softgrasp.envs.physics.base import GRAVITY_M_S2, Sensors, as_batch, lift_profile


class AnalyticRig:
    supports_batching = True

    def __init__(self, stiffness_n_per_m: float, damping_n_s_per_m: float = 0.0,
                 batch_size: int = 1, dt_s: float = 1e-3) -> None:
        self.d = stiffness_n_per_m
        self.c = damping_n_s_per_m
        self._b = batch_size
        self._dt = dt_s
        self.spec = None

    batch_size = property(lambda self: self._b)
    dt_s = property(lambda self: self._dt)
    time_s = property(lambda self: self._t)

    def reset(self, spec, lattice=None) -> Sensors:
        self.spec = spec
        self.width = spec.size_m[0]
        self._t = 0.0
        self.gap = np.full(self._b, self.width + 0.01)
        self.mode = "open"
        self.force = np.zeros(self._b)
        self.rate = np.zeros(self._b)
        self.target = self.gap.copy()
        self.lift0, self.lift_h, self.lift_t0, self.lift_T = 0.0, np.zeros(self._b), 0.0, 1.0
        self.held = np.ones(self._b, dtype=bool)
        self.obj_z = np.zeros(self._b)
        self.palm_force = np.zeros(self._b)
        self.unload = np.zeros(self._b)
        return self.sensors()

    def open_palms(self, gap_m) -> None:
        self.mode, self.gap = "open", as_batch(gap_m, self._b, "gap_m")

    def squeeze_force(self, force_n, ramp_s) -> None:
        self.mode, self.force = "force", as_batch(force_n, self._b, "force_n")

    def squeeze_gap(self, gap_m, rate_m_s) -> None:
        self.mode, self.target, self.rate = "gap", as_batch(gap_m, self._b, "gap_m"), rate_m_s

    def lift_to(self, height_m, duration_s) -> None:
        self.lift_t0, self.lift_T = self._t, duration_s
        self.lift_h = as_batch(height_m, self._b, "height_m")

    def _lift(self, t):
        return lift_profile(t - self.lift_t0, self.lift_h, self.lift_T)

    def advance(self, duration_s: float) -> Sensors:
        for _ in range(max(1, int(round(duration_s / self._dt)))):
            t = self._t + self._dt
            if self.mode == "force":
                gap_new = np.where(self.force > 0, self.width - self.force / self.d, self.gap)
                speed = np.zeros(self._b)
            elif self.mode == "gap":
                step = np.clip(self.target - self.gap, -self.rate * self._dt, self.rate * self._dt)
                gap_new, speed = self.gap + step, -step / self._dt
            else:
                gap_new, speed = self.gap, np.zeros(self._b)
            self.gap = gap_new
            x = np.maximum(self.width - self.gap, 0.0)
            self.palm_force = np.where(x > 0, self.d * x + self.c * speed, 0.0)
            z_prev, z, z_next = self._lift(t - self._dt), self._lift(t), self._lift(t + self._dt)
            accel = (z_next - 2 * z + z_prev) / self._dt**2
            need = self.spec.mass_kg * (GRAVITY_M_S2 + accel)
            lifting = z > 1e-12
            grip = 2 * self.spec.friction * self.palm_force
            self.held &= ~(lifting & (grip < need))
            self.obj_z = np.where(self.held, z, 0.0)
            # Palms sliding up an object left on the ground unload the scale by 2 mu F.
            sliding = (~self.held) & (z_next > z)
            self.unload = np.where(sliding, grip, 0.0)
            self._t = t
        return self.sensors()

    def sensors(self) -> Sensors:
        z = self._lift(self._t)
        half = self.gap / 2
        x = np.maximum(self.width - self.gap, 0.0)
        ext = np.array(self.spec.size_m) * np.ones((self._b, 1))
        ext[:, 0] = self.width - x
        lo = np.stack([-ext[:, 0] / 2, -ext[:, 1] / 2, self.obj_z], 1)
        return Sensors(
            time_s=self._t,
            palm_force_n=np.stack([self.palm_force, self.palm_force], 1),
            palm_x_m=np.stack([-half, half], 1),
            lift_z_m=np.asarray(z, dtype=float) * np.ones(self._b),
            lowest_z_m=self.obj_z.copy(),
            centroid_m=np.stack([0 * z_col(self), 0 * z_col(self), self.obj_z + ext[:, 2] / 2], 1),
            bbox_min_m=lo,
            bbox_max_m=lo + ext,
            ground_force_n=np.where(
                self.obj_z > 0, 0.0, np.maximum(self.spec.mass_kg * GRAVITY_M_S2 - self.unload, 0)
            ),
        )

    def positions_m(self) -> np.ndarray:
        """(B, 8, 3) the corners of the box the sensors report."""
        s = self.sensors()
        lo, hi = s.bbox_min_m, s.bbox_max_m
        corners = [np.stack([(hi if i & 1 else lo)[:, 0], (hi if i & 2 else lo)[:, 1],
                             (hi if i & 4 else lo)[:, 2]], 1) for i in range(8)]
        return np.stack(corners, 1)

    def render_rgb(self, width: int = 320, height: int = 240, view=None) -> np.ndarray:
        return np.zeros((height, width, 3), dtype=np.uint8)

    def cache_key(self) -> str:
        return f"analytic d={self.d!r} c={self.c!r} dt={self._dt!r}"

    def close(self) -> None:
        pass


def z_col(rig: AnalyticRig) -> np.ndarray:
    return np.zeros(rig.batch_size)
