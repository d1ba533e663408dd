"""The PyBullet backend: :class:`BulletBackend`, the soft body and rig of this package's
docstring (batch size 1)."""

from __future__ import annotations

import contextlib
import math
import shutil
import tempfile
from pathlib import Path
from typing import ClassVar

import numpy as np

from softgrasp.envs.model.lattice import Lattice, discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.base import (
    GRAVITY_M_S2,
    Sensors,
    as_batch,
    choose_dt_s,
    filter_coefficient,
    step_count,
)
from softgrasp.envs.physics.bullet.camera import CameraViews
from softgrasp.envs.physics.bullet.control import RigMotors, Setpoints
from softgrasp.envs.physics.bullet.loadable import check_loadable
from softgrasp.envs.physics.bullet.quiet import BulletClient
from softgrasp.envs.physics.bullet.quiet import pybullet as p
from softgrasp.envs.physics.bullet.settings import (
    MODEL_REVISION,
    STABLE_RATIO_TABLE,
    BulletSettings,
    damping_ratio,
    max_stable_dt_s,
    max_stable_ratio,
)
from softgrasp.envs.physics.bullet.stiffness import bullet_constants
from softgrasp.envs.physics.bullet.world import (
    LIFT,
    PALM0,
    PALMS,
    bounding_radius_m,
    build_world,
    check_divergence,
    silence_stdout,
)
from softgrasp.envs.physics.carry import check_inertial_load, quasi_static_shear_n
from softgrasp.envs.util.validation import NON_NEGATIVE, POSITIVE, Bounds, check_range

__all__ = [
    "STABLE_RATIO_TABLE",
    "BulletBackend",
    "BulletSettings",
    "damping_ratio",
    "max_stable_dt_s",
    "max_stable_ratio",
]

# Inward push direction of each palm along x: palm 0 sits at -x and pushes towards +x.
_INWARD = np.array([1.0, -1.0])
# getContactPoints tuple fields (pybullet docs): link index on body A, normal force.
_CONTACT_LINK_A = 3
_CONTACT_NORMAL_FORCE = 9


class BulletBackend(CameraViews):
    """The two-palm rig in a PyBullet deformable world (implements ``GraspBackend``).

    Args:
        settings: numerical and rig settings (defaults: :class:`BulletSettings`).
        dt_s: timestep, s; ``None`` picks ``stability_margin`` times the largest stable step
            (:func:`max_stable_dt_s`, capped at ``max_dt_s``) for each object at ``reset``.
            An explicit step above the largest stable one makes ``reset`` raise
            ``ValueError`` before any step.
        gui: open a PyBullet GUI window instead of the headless DIRECT connection.
        record: keep per-step records (see :attr:`records`).
        batch_size: must be 1 (``supports_batching`` is False); accepted so that every
            backend is built as ``make_backend(name, batch_size=b, ...)``.

    Commands (``squeeze_force``, ``squeeze_gap``, ``lift_to``, ``open_palms``) only set what
    the actuators do; ``advance`` simulates. Every method that steps raises
    ``SimulationDiverged`` within ``check_interval_s`` of simulated time of a blow-up.

    Beyond ``GraspBackend``: :attr:`records`, :meth:`effective_friction`,
    :meth:`segmentation` with :attr:`object_id` and :attr:`rig_id`, :attr:`client`;
    usable as a context manager.
    """

    supports_batching: ClassVar[bool] = False

    def __init__(
        self,
        settings: BulletSettings | None = None,
        dt_s: float | None = None,
        gui: bool = False,
        record: bool = False,
        batch_size: int = 1,
    ) -> None:
        if isinstance(batch_size, bool) or batch_size != 1:
            raise ValueError(
                f"batch_size={batch_size!r}: BulletBackend simulates one copy (batch_size=1);"
                " use the particle backend for batches"
            )
        self.settings = settings or BulletSettings()
        if dt_s is not None:
            check_range("dt_s", dt_s, Bounds(0.0, self.settings.max_dt_s, low_inclusive=False))
        self._requested_dt_s = dt_s
        # Tests inject a blow-up by forcing a step past the stability bound.
        self._unchecked_dt_s: float | None = None
        self._gui = bool(gui)
        self.record = bool(record)
        with silence_stdout(stderr_too=True):  # connecting prints banners on both
            self._client: BulletClient | None = BulletClient(
                connection_mode=p.GUI if self._gui else p.DIRECT
            )
        self._tmpdir = Path(tempfile.mkdtemp(prefix="softgrasp_bullet_"))
        self._dt_s = self.settings.max_dt_s if dt_s is None else float(dt_s)
        self._spec: ObjectSpec | None = None
        self._lattice: Lattice | None = None
        self._records: dict[str, list] = {}

    # -- protocol properties ----------------------------------------------------------------
    @property
    def batch_size(self) -> int:
        return 1

    @property
    def dt_s(self) -> float:
        return self._dt_s

    @property
    def time_s(self) -> float:
        return self._step_count * self._dt_s if self._spec is not None else 0.0

    @property
    def object_id(self) -> int:
        """Bullet body id of the soft body (the segmentation mask carries it)."""
        self._require_reset()
        return self._soft

    @property
    def rig_id(self) -> int:
        """Bullet body id of the palm rig."""
        self._require_reset()
        return self._rig

    @property
    def client(self) -> BulletClient:
        """This backend's own Bullet connection."""
        if self._client is None:
            raise RuntimeError("BulletBackend is closed; create a new one")
        return self._client

    @property
    def records(self) -> dict[str, np.ndarray]:
        """Per-step records since reset, when ``record=True`` (else empty).

        Keys, one row per simulated step: ``time_s`` (S,), ``palm_force_n`` (S, 2) filtered,
        ``palm_force_raw_n`` (S, 2) unfiltered contact sums, ``palm_x_m`` (S, 2),
        ``lift_z_m`` (S,), ``ground_force_n`` (S,). One row per divergence check (every
        ``check_interval_s``): ``check_time_s`` (C,), ``lowest_z_m`` (C,), ``centroid_m``
        (C, 3), ``bbox_min_m`` (C, 3), ``bbox_max_m`` (C, 3).
        """
        return {k: np.asarray(v) for k, v in self._records.items()}

    # -- world ------------------------------------------------------------------------------
    def reset(self, spec: ObjectSpec, lattice: Lattice | None = None) -> Sensors:
        """Build the world: object at rest on the ground, palms open clear of it, lift at 0.

        Raises ``ValueError`` before any step if an explicit ``dt_s`` is above the stable
        bound for this object, or if it has regions of their own material.
        """
        if spec.regions or spec.stiffening_strain is not None or spec.yield_strain is not None:
            raise ValueError("an object with regions, stiffening or yield needs a mass and a"
                             " law per particle and per spring; PyBullet's soft body shares"
                             " one linear spring and one mass among its nodes and links: use"
                             " backend='particles'")
        lat = discretize(spec) if lattice is None else lattice
        if lat.spec != spec:
            raise ValueError("lattice.spec differs from spec; pass the lattice of this spec")
        # Before loadSoftBody, which hangs on some meshes past any time budget (loadable.py).
        check_loadable(lat.tetrahedra(), lat.num_particles, f"{spec.shape} of size {spec.size_m}")
        self._dt_s = self._choose_dt(lat)
        c = self.client
        s = self.settings
        self._spec, self._lattice = spec, lat
        world = build_world(c, s, lat, self._dt_s, self._tmpdir)
        self._ground, self._soft, self._soft_friction, self._rig = world
        self._bind_hot_calls()
        self._step_count = 0
        self._cmd = Setpoints()
        self._motors = RigMotors(c, self._rig, s)
        self._palm_force = (0.0, 0.0)
        self._palm_raw = (0.0, 0.0)
        self._ground_force = 0.0
        self._ground_sum = 0.0
        self._ema = filter_coefficient(self._dt_s, s.force_filter_tau_s)
        self._ground_ema = filter_coefficient(self._dt_s, s.ground_filter_tau_s)
        self._limits = s.divergence
        self._check_every = max(1, int(s.check_interval_s / self._dt_s))
        self._records = {}
        self._lateral, self._gravity_scale = 0.0, 1.0
        pts = self._read_nodes()
        self._start_radius = max(bounding_radius_m(pts), lat.alpha_m)
        self._last_check_pts = pts
        self._last_check_step = 0
        self.open_palms(float(pts[:, 0].max() - pts[:, 0].min()) + 2.0 * s.open_clearance_m)
        # Settle; the scale reading is the mean over the second half (the landing transient
        # is over, an undamped object still rings), and seeds the ground filter.
        self.advance(s.settle_s / 2.0)
        self._ground_sum, first = 0.0, self._step_count
        self.advance(s.settle_s / 2.0)
        if self._step_count > first:
            self._ground_force = self._ground_sum / (self._step_count - first)
        return self.sensors()

    def _choose_dt(self, lat: Lattice) -> float:
        s = self.settings
        if self._unchecked_dt_s is not None:
            return float(self._unchecked_dt_s)
        k_mu = bullet_constants(lat, s.bending_fraction, s.damping_map)
        largest = max_stable_dt_s(lat, k_mu)
        detail = ""
        if self._requested_dt_s is not None:
            omega = math.sqrt(k_mu[0] / lat.particle_mass_kg)
            detail = (
                f"r = dt*sqrt(k/m_node) = {self._requested_dt_s * omega:.3g} for this object"
                f" (k={k_mu[0]:g} N/m, m_node={lat.particle_mass_kg:.3g}"
                f" kg, damping ratio {damping_ratio(lat, k_mu):.3g}), above the stable"
                f" r_max={largest * omega:.3g}"
            )
        default = min(s.max_dt_s, s.stability_margin * largest)
        return choose_dt_s(self._requested_dt_s, largest, default, detail)

    def _bind_hot_calls(self) -> None:
        """Look the per-step calls up once: BulletClient builds a new partial per access."""
        c = self.client
        self._step_sim = c.stepSimulation
        self._joint_states = c.getJointStates
        self._contacts = c.getContactPoints
        self._mesh = c.getMeshData

    def cache_key(self) -> str:
        """Everything besides the object that changes results: the procedures' oracle cache
        keys on it."""
        dt = "auto" if self._requested_dt_s is None else repr(self._requested_dt_s)
        return (f"BulletBackend(revision={MODEL_REVISION}, pybullet={p.getAPIVersion()},"
                f" dt={dt}, {self.settings!r})")

    def effective_friction(self) -> float:
        """Palm-object friction coefficient as Bullet combines it: the soft body's
        frictionCoeff times the palm's lateralFriction read back with getDynamicsInfo."""
        self._require_reset()
        palm = self.client.getDynamicsInfo(self._rig, PALM0)[1]
        return float(self._soft_friction * palm)

    # -- commands ---------------------------------------------------------------------------
    def open_palms(self, gap_m: float | np.ndarray) -> None:
        """Put the palms at ``gap_m`` apart, symmetric about x = 0, held by position control."""
        self._require_reset()
        gap = float(as_batch(gap_m, 1, "gap_m")[0])
        self._check_gap(gap, "gap_m")
        x = self._joint_x_for_gap(gap)
        self._motors.place_palms(x)
        self._cmd.hold(x)

    def squeeze_force(self, force_n: float | np.ndarray, ramp_s: float) -> None:
        """Force mode: each palm pushes inward with ``force_n``, ramped in over ``ramp_s``."""
        self._require_reset()
        force = float(as_batch(force_n, 1, "force_n")[0])
        check_range("force_n", force, NON_NEGATIVE)
        check_range("ramp_s", ramp_s, NON_NEGATIVE)
        if self._cmd.mode != "force":
            self._motors.release_palms()
        self._cmd.push(force, self.time_s, ramp_s)

    def squeeze_gap(self, gap_m: float | np.ndarray, rate_m_s: float) -> None:
        """Displacement mode: close (or open) the gap to ``gap_m`` at ``rate_m_s``, then hold
        the palms there stiffly under position control."""
        self._require_reset()
        gap = float(as_batch(gap_m, 1, "gap_m")[0])
        self._check_gap(gap, "gap_m")
        check_range("rate_m_s", rate_m_s, POSITIVE)
        x0, x1 = (float(v) for v in self._joint_positions()[1:])
        self._cmd.move((x0, x1), self._joint_x_for_gap(gap), rate_m_s, self.time_s)

    def lift_to(self, height_m: float | np.ndarray, duration_s: float) -> None:
        """Raise the lift from its current target to ``height_m`` along ``lift_profile``."""
        self._require_reset()
        height = float(as_batch(height_m, 1, "height_m")[0])
        lift_range = self.settings.lift_range_m
        check_range("height_m", height, Bounds(-lift_range, lift_range))
        check_range("duration_s", duration_s, POSITIVE)
        self._cmd.lift(height, duration_s, self.time_s)

    def set_inertial_load(self, lateral_accel_m_s2: float = 0.0,
                          gravity_scale: float = 1.0) -> None:
        """``base.CarryBackend.set_inertial_load`` through the world's gravity vector. It
        acts on the rig too, whose joints are motor-held (lift along z, palms along x), so
        only the object feels the lateral part."""
        self._require_reset()
        self._lateral, self._gravity_scale = check_inertial_load(lateral_accel_m_s2,
                                                                 gravity_scale)
        self.client.setGravity(0.0, -self._lateral, -GRAVITY_M_S2 * self._gravity_scale)

    def palm_shear_n(self) -> np.ndarray:
        """(1, 2) quasi-static shear estimate per palm, N (``carry.quasi_static_shear_n``)."""
        self._require_reset()
        assert self._spec is not None
        return quasi_static_shear_n(self._spec.mass_kg, self._lateral, self._gravity_scale,
                                    self._ground_force, np.asarray(self._palm_force))[None, :]

    def _joint_x_for_gap(self, gap_m: float) -> tuple[float, float]:
        """Palm joint positions for an effective gap: Bullet stops the palm faces one
        collision margin short of the nodes, so the joints sit that much further out
        (``Sensors.palm_x_m`` reports the effective faces, base.py)."""
        half = gap_m / 2.0 + self.settings.collision_margin_m
        return (-half, half)

    def _face_x(self, joint_x: np.ndarray) -> np.ndarray:
        """Effective contact faces (m) of the palms at joint positions ``joint_x`` (2,)."""
        return joint_x + self.settings.collision_margin_m * _INWARD

    def _check_gap(self, gap: float, name: str) -> None:
        check_range(name, gap, Bounds(0.0, 2.0 * self.settings.palm_travel_m, low_inclusive=False))

    # -- stepping ---------------------------------------------------------------------------
    def advance(self, duration_s: float) -> Sensors:
        """Simulate ``duration_s`` (rounded up to whole steps); return the sensors after it."""
        self._require_reset()
        check_range("duration_s", duration_s, NON_NEGATIVE)
        for _ in range(step_count(duration_s, self._dt_s)):
            self._one_step()
        return self.sensors()

    def _one_step(self) -> None:
        self._motors.drive(self._cmd, (self._step_count + 1) * self._dt_s)
        self._step_sim()
        self._step_count += 1
        self._sense_contacts()
        if self.record:
            self._record_step()
        if self._step_count - self._last_check_step >= self._check_every:
            self._check_divergence(self._read_nodes())

    def _sense_contacts(self) -> None:
        # Plain floats: this runs every step, and numpy's per-call overhead would dominate.
        raw0 = raw1 = 0.0
        for cp in self._contacts(self._rig, self._soft):
            if cp[_CONTACT_LINK_A] == PALM0:
                raw0 += cp[_CONTACT_NORMAL_FORCE]
            else:  # only the palms carry collision shapes
                raw1 += cp[_CONTACT_NORMAL_FORCE]
        ground = 0.0
        for cp in self._contacts(self._ground, self._soft):
            ground += cp[_CONTACT_NORMAL_FORCE]
        a = self._ema
        f0, f1 = self._palm_force
        self._palm_raw = (raw0, raw1)
        self._palm_force = (f0 + a * (raw0 - f0), f1 + a * (raw1 - f1))
        self._ground_force += self._ground_ema * (ground - self._ground_force)
        self._ground_sum += ground

    def _record_step(self) -> None:
        r = self._records
        x = self._joint_positions()
        r.setdefault("time_s", []).append(self.time_s)
        r.setdefault("palm_force_n", []).append(self._palm_force)
        r.setdefault("palm_force_raw_n", []).append(self._palm_raw)
        r.setdefault("palm_x_m", []).append(self._face_x(x[1:]))
        r.setdefault("lift_z_m", []).append(x[0])
        r.setdefault("ground_force_n", []).append(self._ground_force)

    def _read_nodes(self) -> np.ndarray:
        return np.asarray(self._mesh(self._soft, flags=p.MESH_DATA_SIMULATION_MESH)[1])

    def _joint_positions(self) -> np.ndarray:
        return np.array([st[0] for st in self._joint_states(self._rig, (LIFT, *PALMS))])

    def _check_divergence(self, pts: np.ndarray) -> None:
        s = self.settings
        t = self.time_s
        if self.record:
            r = self._records
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            r.setdefault("check_time_s", []).append(t)
            r.setdefault("lowest_z_m", []).append(lo[2])
            r.setdefault("centroid_m", []).append(pts.mean(axis=0))
            r.setdefault("bbox_min_m", []).append(lo)
            r.setdefault("bbox_max_m", []).append(hi)
        check_divergence(
            t, pts, self._last_check_pts, (self._step_count - self._last_check_step) * self._dt_s,
            self._start_radius, self._joint_positions()[1:], self._limits, s.palm_travel_m,
            s.palm_cross_tolerance_m,
        )
        self._last_check_pts = pts
        self._last_check_step = self._step_count

    # -- sensing ----------------------------------------------------------------------------
    def sensors(self) -> Sensors:
        self._require_reset()
        pts = self._read_nodes()
        x = self._joint_positions()
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return Sensors(
            time_s=self.time_s,
            palm_force_n=np.array([self._palm_force]),
            palm_x_m=self._face_x(x[1:])[None, :],
            lift_z_m=x[:1].copy(),
            lowest_z_m=lo[2:3].copy(),
            centroid_m=pts.mean(axis=0)[None, :],
            bbox_min_m=lo[None, :],
            bbox_max_m=hi[None, :],
            ground_force_n=np.array([self._ground_force]),
        )

    def positions_m(self) -> np.ndarray:
        """(1, N, 3) soft-body node positions in lattice order, m (a copy)."""
        self._require_reset()
        return self._read_nodes()[None]

    # -- lifetime ---------------------------------------------------------------------------
    def _require_reset(self) -> None:
        if self._client is None:
            raise RuntimeError("BulletBackend is closed; create a new one")
        if self._spec is None:
            raise RuntimeError("call reset(spec) before stepping or sensing the BulletBackend")

    def close(self) -> None:
        """Disconnect and delete the temporary files; safe to call more than once."""
        if self._client is not None:
            with contextlib.suppress(p.error):
                self._client.disconnect()
            self._client = None
        shutil.rmtree(self._tmpdir, ignore_errors=True)

    def __enter__(self) -> BulletBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close()

