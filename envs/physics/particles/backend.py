"""The particle backend: :class:`ParticleBackend`, this package's model, B copies at once."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from softgrasp.envs.model.lattice import Lattice, discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics import ragged
from softgrasp.envs.physics.base import (
    GRAVITY_M_S2,
    Sensors,
    SimulationDiverged,
    as_batch,
    choose_dt_s,
    step_count,
)
from softgrasp.envs.physics.carry import check_inertial_load, stick_spring_shear_n
from softgrasp.envs.physics.particles import gap_schedule, kernel
from softgrasp.envs.physics.particles import state as particle_state
from softgrasp.envs.physics.particles.prefix_memo import PrefixMemo
from softgrasp.envs.physics.particles.readings import ParticleReadings
from softgrasp.envs.physics.particles.settings import (
    Derived,
    ParticleSettings,
    derive,
    same_lattice,
)
from softgrasp.envs.physics.render import SceneView, render_side_view
from softgrasp.envs.util.validation import NON_NEGATIVE, POSITIVE, Bounds, check_choice, check_range

INTEGRATORS = ("symplectic", "explicit")
# set_inertial_load's lateral force: a velocity kick before each chunk of steps this long (the
# kernel's gravity is along z only); 1 ms lumps a few mm/s of a few m/s^2.
LATERAL_KICK_S = 1e-3


class ParticleBackend(ParticleReadings):
    """The paper's particle system on the two-palm rig; implements ``GraspBackend``.

    Args:
        batch_size: B independent copies of one object, each with its own commands.
        dt_s: time step in s; None picks the default (``settings.py``). A step above the
            largest ``settings.step_rule`` accepts raises ``ValueError`` at reset.
        integrator: ``"symplectic"`` (default) or ``"explicit"`` (the paper's update).
        gravity_m_s2: gravity along -z; 0 for tests of the free lattice.
        settings: the numerical settings, :class:`ParticleSettings`.
        threads: split the batch into this many chunks of copies stepped in parallel
            (``softgrasp.envs.physics.ragged``; each chunk keeps >= ``SIMD_MIN_BATCH`` copies, so
            small batches stay whole). Results are bit for bit those of one thread.
        replay_prefix: restore, rather than simulate again, the states after a reset of
            the same object and after its first palm closing (``prefix_memo``; bit for bit).

    The step and contact stiffness depend on the lattice, so they are fixed at
    :meth:`reset`; ``dt_s`` reads the step in force. After ``SimulationDiverged`` the state
    is left where it blew up: call :meth:`reset` before using the backend again.
    """

    supports_batching: ClassVar[bool] = True

    def __init__(
        self,
        batch_size: int = 1,
        dt_s: float | None = None,
        integrator: str = "symplectic",
        gravity_m_s2: float = GRAVITY_M_S2,
        settings: ParticleSettings | None = None,
        threads: int = 1,
        replay_prefix: bool = True,
    ) -> None:
        check_range("batch_size", batch_size, Bounds(1, math.inf, integer=True))
        check_range("threads", threads, Bounds(1, 1024, integer=True))
        check_choice("integrator", integrator, INTEGRATORS)
        if dt_s is not None:
            check_range("dt_s", dt_s, POSITIVE)
        check_range("gravity_m_s2", gravity_m_s2, Bounds(0.0, 1e3))
        self._batch = int(batch_size)
        self._chunks = ragged.chunk_bounds(self._batch, int(threads))
        self._dt_request = dt_s
        self._integrator = integrator
        self._gravity = float(gravity_m_s2)
        self.settings = settings if settings is not None else ParticleSettings()
        self._lattice: Lattice | None = None
        self._derived: Derived | None = None
        self._dt = float("nan")
        self._steps = 0
        self._lateral = 0.0
        self._memo = PrefixMemo(enabled=bool(replay_prefix))

    # -- protocol properties ----------------------------------------------------------------
    @property
    def batch_size(self) -> int:
        return self._batch

    @property
    def dt_s(self) -> float:
        """The time step in force (NaN before the first reset)."""
        return self._dt

    @property
    def time_s(self) -> float:
        return self._steps * self._dt

    @property
    def lattice(self) -> Lattice:
        self._require_reset()
        assert self._lattice is not None
        return self._lattice

    @property
    def contact_stiffness_n_per_m(self) -> tuple[float, float]:
        """(normal k_c, tangential k_t) penalty stiffness of every contact, N/m."""
        d = self._require_reset()
        return d.kc, d.kt

    @property
    def max_dt_s(self) -> float:
        """The largest step this lattice accepts under ``settings.step_rule``."""
        return self._require_reset().max_dt_for(self.settings)

    def stability_ratio(self) -> float:
        """r = sqrt((omega dt)^2 + 2 gamma dt) of the step in force (``settings.py``)."""
        d = self._require_reset()
        return math.sqrt(d.omega2 * self._dt**2 + 2.0 * d.gamma * self._dt)

    # -- world ------------------------------------------------------------------------------
    def reset(self, spec: ObjectSpec, lattice: Lattice | None = None) -> Sensors:
        """Object at rest on the ground (the linear static sag under gravity, then
        ``settle_s`` simulated), palms open ``open_clearance_fraction`` of its width clear,
        lift at 0, time 0. The lattice defaults to ``discretize(spec)`` (reused while the
        spec is unchanged); the derived constants are cached per lattice."""
        if lattice is None:
            known = self._lattice is not None and self._lattice.spec == spec
            lattice = self._lattice if known else discretize(spec)
        elif lattice.spec != spec:
            raise ValueError("lattice.spec differs from spec: pass the lattice of this spec")
        if self._lattice is None or self._derived is None or not same_lattice(
            lattice, self._lattice
        ):
            self._derived = derive(lattice, self.settings, self._gravity)
        self._lattice = lattice
        d = self._derived
        self._dt = choose_dt_s(self._dt_request, d.max_dt_for(self.settings),
                               d.default_dt_for(self.settings), d.bound_detail(self.settings))
        if self._memo.reset(self, lattice, (self._dt, self._integrator, self._gravity,
                                            self.settings)):
            return self.sensors()
        self._allocate(lattice)
        # Without a static sag (an object resting on one particle) it settles dynamically,
        # which takes longer than trimming the sag's residual.
        settle = self.settings.settle_s if d.sag is not None else self.settings.dynamic_settle_s
        self._settle(step_count(settle, self._dt))
        self._steps = 0
        self._memo.settled(self)
        return self.sensors()

    def _settle(self, n_steps: int) -> None:
        """``n_steps``, or fewer in pieces of ``settle_s`` once every particle is slower than
        ``settle_speed_m_s`` (when that is set)."""
        tol = self.settings.settle_speed_m_s
        piece = max(step_count(self.settings.settle_s, self._dt), 1) if tol > 0.0 else n_steps
        for done in range(0, n_steps, piece):
            self._run(min(piece, n_steps - done))
            if tol > 0.0 and float(np.max(np.abs(self._state.vel))) < tol:
                break

    def _allocate(self, lattice: Lattice) -> None:
        d = self._derived
        assert d is not None
        g = particle_state.allocate(lattice, d, self.settings, self._batch, self._dt,
                                    self._gravity)
        (self._state, self._springs, self._env, self._anchors, self._palms, self._lift,
         self._sensing, self._limits) = g.groups
        self._extent = g.extent_m
        self._steps = 0
        self._lateral = 0.0
        self.open_palms(g.open_gap_m)

    def _require_reset(self) -> Derived:
        if self._derived is None or self._lattice is None:
            raise RuntimeError("call reset(spec) before using the backend")
        return self._derived

    # -- commands ---------------------------------------------------------------------------
    def open_palms(self, gap_m: float | np.ndarray) -> None:
        """Place the palms ``gap_m`` apart at once (position mode); their contacts restart."""
        self._require_reset()
        self._memo.end()
        gap = as_batch(gap_m, self._batch, "gap_m")
        if np.any(gap <= 0):
            raise ValueError(f"gap_m={gap_m!r} must be positive")
        palms = self._palms
        palms.palm_x[0] = -gap / 2.0
        palms.palm_x[1] = gap / 2.0
        palms.target_x[:] = palms.palm_x
        palms.palm_v[:] = 0.0
        palms.mode[:] = 0
        self._anchors.p_on[:] = 0
        limit = self.settings.max_palm_travel_factor * self._extent + float(gap.max())
        self._limits = self._limits._replace(palm_limit=max(self._limits.palm_limit, limit))

    def squeeze_force(self, force_n: float | np.ndarray, ramp_s: float) -> None:
        """Force mode: ramp each palm's command linearly from the present one (or, coming
        from position mode, the present sensed force) to ``force_n`` over ``ramp_s``.

        A palm not yet touching closes at about F / c (the palm damping), so close the
        palms to touch first (as the procedures do) rather than from far open."""
        self._require_reset()
        force = as_batch(force_n, self._batch, "force_n")
        if np.any(force < 0):
            raise ValueError(f"force_n={force_n!r} must be >= 0 (each palm pushes inward)")
        check_range("ramp_s", ramp_s, NON_NEGATIVE)
        self._memo.end()
        palms = self._palms
        palms.f_from[:] = np.where(
            palms.mode == 1, self._current_command(), self._sensing.palm_f_filt.mean(axis=0)
        )
        palms.f_to[:] = force
        if np.any(palms.mode == 0):
            palms.palm_v[:, palms.mode == 0] = 0.0
        palms.mode[:] = 1
        self._palms = palms._replace(f_t0=self.time_s, f_ramp=float(ramp_s))

    def _current_command(self) -> np.ndarray:
        palms = self._palms
        ramp = 1.0
        if palms.f_ramp > 0.0:
            ramp = min(max((self.time_s - palms.f_t0) / palms.f_ramp, 0.0), 1.0)
        return palms.f_from + (palms.f_to - palms.f_from) * ramp

    def squeeze_gap(self, gap_m: float | np.ndarray, rate_m_s: float) -> None:
        """Position mode: each palm moves at ``rate_m_s / 2`` to its target, then holds."""
        self._require_reset()
        gap = as_batch(gap_m, self._batch, "gap_m")
        if np.any(gap <= 0):
            raise ValueError(f"gap_m={gap_m!r} must be positive")
        check_range("rate_m_s", rate_m_s,
                    Bounds(0.0, self.settings.max_node_speed_m_s, low_inclusive=False))
        self._memo.command(("gap", gap.tobytes(), float(rate_m_s)))
        palms = self._palms
        palms.target_x[0] = -gap / 2.0
        palms.target_x[1] = gap / 2.0
        palms.palm_speed[:] = rate_m_s / 2.0
        palms.mode[:] = 0

    def lift_to(self, height_m: float | np.ndarray, duration_s: float) -> None:
        """Both palms rise from the present lift height to ``height_m`` (minimum jerk)."""
        self._require_reset()
        height = as_batch(height_m, self._batch, "height_m")
        check_range("duration_s", duration_s, POSITIVE)
        self._memo.end()
        lift = self._lift
        self._lift = lift._replace(lift_z0=lift.lift_z.copy(), lift_dz=height - lift.lift_z,
                                   lift_t0=self.time_s, lift_dur=float(duration_s))

    def set_inertial_load(self, lateral_accel_m_s2: float = 0.0,
                          gravity_scale: float = 1.0) -> None:
        """``base.CarryBackend.set_inertial_load``; one value for every copy (the kernel's
        gravity is one scalar). Gravity is exact; the lateral force is a velocity kick of
        -a dt_chunk before each ``LATERAL_KICK_S`` chunk of steps (the kernel has no lateral
        body force). The poured weight adds no inertia."""
        self._require_reset()
        self._memo.end()
        self._lateral, scale = check_inertial_load(lateral_accel_m_s2, gravity_scale)
        self._env = self._env._replace(gravity=self._gravity * scale)

    def palm_shear_n(self) -> np.ndarray:
        """(B, 2) stick-spring shear at each palm, N (``carry.stick_spring_shear_n``)."""
        d = self._require_reset()
        return stick_spring_shear_n(self._state.pos, self._state.vel, self._dt,
                                    self._lift.lift_z, self._anchors.p_anchor,
                                    self._anchors.p_on, d.kt)

    # -- stepping ---------------------------------------------------------------------------
    def advance(self, duration_s: float) -> Sensors:
        """Simulate ``duration_s`` rounded up to whole steps; raises ``SimulationDiverged``."""
        self._require_reset()
        check_range("duration_s", duration_s, NON_NEGATIVE)
        n_steps = step_count(duration_s, self._dt)
        if not self._memo.replay(self, n_steps):
            self._run(n_steps)
            self._memo.advanced(self)
        return self.sensors()

    def step(self, n_steps: int = 1) -> None:
        """Advance exactly ``n_steps`` time steps (for tests and benchmarks)."""
        self._require_reset()
        self._memo.end()
        self._run(int(n_steps))

    def _run(self, n_steps: int) -> None:
        if n_steps <= 0:
            return
        if self._lateral != 0.0:
            chunk = step_count(LATERAL_KICK_S, self._dt)
            done = 0
            while done < n_steps:
                k = min(chunk, n_steps - done)
                self._state.vel[1] -= self._lateral * k * self._dt
                self._run_kernel(k)
                done += k
            return
        self._run_kernel(n_steps)

    def _plain_groups(self) -> tuple:
        groups = (self._state, self._springs, self._env, self._anchors, self._palms,
                  self._lift, self._sensing, self._limits)
        # The plain tuples hold the same arrays while no group was replaced (commands that
        # change a scalar replace their named tuple): reuse them, a step is ~3 us.
        cached = getattr(self, "_plain", None)
        if cached is None or any(a is not b for a, b in zip(cached[0], groups, strict=True)):
            cached = self._plain = (groups, kernel.plain(*groups))
        return cached[1]

    def _run_kernel(self, n_steps: int) -> None:
        clock = (self.time_s, self._dt, n_steps, self._integrator == "symplectic")
        job = (*self._plain_groups(), clock)
        # Alone, in chunks of copies, or in a lockstep pass with other objects. In chunks,
        # after a divergence the other chunks may have run on past its step: the state is
        # left where it blew up, as documented, and the error is the one-call error.
        self._count_steps(*ragged.run(job, self._chunks))

    def _count_steps(self, done: int, code: int, copy: int, value: float) -> None:
        self._steps += int(done)
        if code != 0:
            raise SimulationDiverged(
                self.time_s,
                f"{kernel.DIVERGENCE_CAUSES[int(code)]} (copy {copy}, value {value:.4g})",
            )

    def follow_gap_schedule(self, gaps_m: np.ndarray, rates_m_s: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each row k: ``squeeze_gap(gaps_m[k], rates_m_s[k])``, then one step; in one
        kernel call (``softgrasp.envs.physics.particles.gap_schedule``), bit for bit that loop,
        which runs
        instead where the call does not apply (a lateral load, copies in chunks, a command
        ``squeeze_gap`` refuses: it raises at its row, as the loop does).

        ``gaps_m`` (n, B), ``rates_m_s`` (n,). Returns ``time_s`` (n,), ``palm_gap_m`` and
        ``squeeze_force_n`` (n, B), read after each step.
        """
        self._require_reset()
        self._memo.end()
        gaps = np.asarray(gaps_m, dtype=float).reshape(len(rates_m_s), self._batch)
        rates = np.asarray(rates_m_s, dtype=float)
        n = len(rates)
        fused = (self._lateral == 0.0 and len(self._chunks) == 1
                 and bool(np.all(np.isfinite(gaps)) and np.all(gaps > 0))
                 and bool(np.all((rates > 0.0) & (rates <= self.settings.max_node_speed_m_s))))
        if not fused:
            t, gap, force = np.empty(n), np.empty((n, self._batch)), np.empty((n, self._batch))
            for k in range(n):
                self.squeeze_gap(gaps[k], float(rates[k]))
                s = self.advance(self._dt)
                t[k], gap[k], force[k] = s.time_s, s.palm_gap_m, s.squeeze_force_n
            return t, gap, force
        rec_x, rec_f = np.empty((n, self._batch, 2)), np.empty((n, self._batch, 2))
        steps0 = self._steps
        job = ragged.Call(gap_schedule.run_gap_schedule, (
            *self._plain_groups(), steps0, self._dt, self._integrator == "symplectic",
            *gap_schedule.schedule_commands(gaps, rates), rec_x, rec_f))
        self._count_steps(*ragged.run(job, self._chunks))
        # Sensors' own arithmetic on rows laid out as its (B, 2): palm 1's x minus palm 0's,
        # and the mean of the palms' forces.
        return ((steps0 + np.arange(1, n + 1)) * self._dt, rec_x[:, :, 1] - rec_x[:, :, 0],
                rec_f.mean(axis=2))

    def render_rgb(self, width: int = 320, height: int = 240,
                   view: SceneView | None = None) -> np.ndarray:
        """(height, width, 3) uint8 side view (x-z plane) of copy 0: ground, palms and the
        particles coloured by strain, in ``view`` (default: around the rest shape;
        :func:`softgrasp.envs.physics.render.render_side_view`)."""
        return render_side_view(self.positions_m()[0], self.sensors(), self.lattice, view,
                                width, height)

    def set_state(self, positions_m: np.ndarray, velocities_m_s: np.ndarray) -> None:
        """Overwrite the particle state with (B, N, 3) or (N, 3) arrays; contacts restart.

        For tests and diagnostics (an object placed in free space, a stretched state).
        """
        self._require_reset()
        self._memo.end()
        shape = (self._batch, self._state.pos.shape[1], 3)
        for name, arr in (("positions_m", positions_m), ("velocities_m_s", velocities_m_s)):
            a = np.asarray(arr, dtype=float)
            if a.shape not in (shape, shape[1:]) or not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be finite with shape {shape} or {shape[1:]}")
        pos = np.broadcast_to(np.asarray(positions_m, dtype=float), shape)
        vel = np.broadcast_to(np.asarray(velocities_m_s, dtype=float), shape)
        self._state.pos[:] = pos.transpose(2, 1, 0)
        self._state.vel[:] = vel.transpose(2, 1, 0)
        self._anchors.g_on[:] = 0
        self._anchors.p_on[:] = 0

    def cache_key(self) -> str:
        """Everything besides the object that changes results (for the oracle's cache)."""
        return (
            f"{type(self).__name__}(dt_s={self._dt_request!r}, integrator={self._integrator!r},"
            f" gravity_m_s2={self._gravity!r}, settings={self.settings!r})"
        )

    def close(self) -> None:
        """Release the state arrays; safe to call twice."""
        self._lattice = None
        self._derived = None


__all__ = ["INTEGRATORS", "ParticleBackend", "ParticleSettings"]
