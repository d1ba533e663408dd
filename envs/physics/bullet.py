"""PyBullet backend: a mass-spring soft body squeezed by a two-palm rig (batch size 1).

The object is the lattice's tetrahedral VTK export loaded as a Bullet mass-spring soft body
in a deformable world; the rig is a fixed-base multibody with a stiff lift joint along z and
two flat palms on prismatic joints along x. See design.md ("Measured in PyBullet 3.2.7") for
the facts the choices below rest on.

Parameter mapping (ObjectSpec -> Bullet):
    spring_stiffness_n_per_m k  -> springElasticStiffness = k (every tet edge is one spring);
        Bullet's own bending springs (nodes two links apart) get ``bending_fraction * k``.
    spring_damping_n_s_per_m mu -> springDampingStiffness = mu with
        springDampingAllDirections=0: Bullet then damps the relative velocity projected on
        the spring direction, mu (v_rel . d_hat) d_hat, which is the paper's Kelvin term.
    mass_kg                     -> loadSoftBody(mass=...) is the total mass, shared equally
        by the nodes as the lattice's particle_mass_kg (checked: the resting ground force
        reads m g).
    friction mu_f               -> Bullet multiplies the soft body's frictionCoeff by the
        palm's lateralFriction; the palm keeps ``palm_lateral_friction`` and the soft body
        gets mu_f / palm_lateral_friction, so the effective palm-object coefficient is mu_f.

Stability, re-measured here with r = dt * sqrt(k / m_node) and the damping ratio
zeta = mu / (2 sqrt(k m_node)): 4 cm cube, 0.1 kg, 27 nodes (k = 500 N/m squeezed at 2 N;
k = 2000 N/m at 6 N) and 64 nodes (k = 500 N/m at 2 N and 6 N), each settled on the ground,
squeezed 0.3 s, lifted 5 cm in 0.3 s and held 0.1 s; r stepped 0.4, 0.5, 0.6, 0.7, 0.8, 1.0,
1.2. Last stable r / first r that blew up (within 10-40 ms, at ground or palm contact):

    zeta = 0     27 nodes 0.6 / 0.7, 64 nodes 0.5 / 0.6
    zeta = 0.05  0.7 / 0.8 for all three objects
    zeta = 0.1   0.8 / 1.0 for all three objects
    zeta = 0.2   stable up to 1.2 (the largest tried) for 27 and 64 nodes

Then on other shapes (default lattices, squeezed at 3 m g, same lift): 6 cm sphere 0.15 kg
k = 1000 (32 nodes), 5x8 cm cylinder 0.2 kg k = 500 (72 nodes), 5x7x6 cm ellipsoid 0.1 kg
k = 2000 (20 nodes). zeta = 0: 0.6 / 0.7, 0.5 / 0.6, 0.7 / 0.8; zeta = 0.1: 0.8 / 1.0
(the sphere's blow-up at r = 1.0 came only after 0.85 s), 0.8 / 1.0, stable to 1.0.

Undamped objects are much less stable than design.md's r <= 1.1 (measured on damped
objects): Bullet treats spring damping implicitly, so damping buys step size. The backend
refuses an explicit dt above r_max(zeta) interpolated in ``STABLE_RATIO_TABLE`` and by
default steps at ``stability_margin`` (0.8) of it, capped at ``max_dt_s``. The bounding box
check catches the slow (0.1-0.3 s) blow-ups just above the bound, the node speed check the
fast ones.

Sensing: palm forces are the sums of getContactPoints(palm, soft) normal forces per palm,
smoothed by an exponential moving average (``force_filter_tau_s``); the ground force likewise
from ground-soft contacts (``ground_filter_tau_s``), and reset() reports the mean over the
second half of its settle. Measured here: the steady filtered palm force was within 0.6% of
the command in every stable run of the sweep above (2 and 6 N; 0.05-2 N in the procedures),
raw contact sums scatter ~5% step to step; the resting weight read within 1% of m g for
damped objects and within 3% for undamped ones (they ring +-5% on the ground).

Contact quirks: Bullet stops a palm one collision margin (1 mm) short of the nodes, so the
backend reports, and takes commands in, effective faces moved inward by the margin (the gap
at first touch is the object's width, base.py). Bullet also resolves the soft contact after
the joint motors: a position-controlled palm gives about F dt^2 / m_palm per step, and a
touching palm leaves each step with an outward velocity that the motor cancels on the next
(see ``squeeze_force``).
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import pybullet as p
from pybullet_utils.bullet_client import BulletClient

from envs.lattice import Lattice, discretize
from envs.objects import ObjectSpec, check_range
from envs.physics.base import (
    GRAVITY_M_S2,
    Sensors,
    SimulationDiverged,
    as_batch,
    lift_profile,
)

_POSITIVE = (0.0, math.inf, False, False)
_NON_NEGATIVE = (0.0, math.inf, True, False)

# (damping ratio zeta, largest r that held) from the sweep in the module docstring: the
# last stable r of every object measured at that zeta (64 nodes set the zeta = 0 bound).
STABLE_RATIO_TABLE = ((0.0, 0.5), (0.05, 0.7), (0.1, 0.8), (0.2, 1.1))

# Joint indices of the rig URDF below (lift first, then the -x palm, then the +x palm).
_LIFT, _PALM0, _PALM1 = 0, 1, 2
_PALMS = (_PALM0, _PALM1)
_JOINTS = (_LIFT, _PALM0, _PALM1)
# Inward push direction of each palm along x: palm 0 sits at -x and pushes towards +x.
_INWARD = np.array([1.0, -1.0])
# getContactPoints tuple fields (pybullet docs): link index on body A, normal force.
_CONTACT_LINK_A = 3
_CONTACT_NORMAL_FORCE = 9
# Bullet stores friction as float: the read-back matches to single precision.
_FRICTION_RTOL = 1e-6

_RIG_URDF = """<?xml version="1.0"?>
<robot name="softgrasp_rig">
  <link name="world">
    <inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="lift" type="prismatic">
    <parent link="world"/><child link="carriage"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="{lift_lo}" upper="{lift_hi}" effort="{lift_force}" velocity="{vmax}"/>
  </joint>
  <link name="carriage">
    <inertial><mass value="{lift_mass}"/>
      <inertia ixx="{lift_i}" iyy="{lift_i}" izz="{lift_i}" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
{palms}
</robot>
"""

_PALM_URDF = """  <joint name="palm{i}" type="prismatic">
    <parent link="carriage"/><child link="palm{i}"/>
    <origin xyz="0 0 {zc}"/><axis xyz="1 0 0"/>
    <limit lower="{lo}" upper="{hi}" effort="{effort}" velocity="{vmax}"/>
  </joint>
  <link name="palm{i}">
    <inertial><origin xyz="{ox} 0 0"/><mass value="{mass}"/>
      <inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision><origin xyz="{ox} 0 0"/><geometry><box size="{t} {w} {h}"/></geometry>
    </collision>
    <visual><origin xyz="{ox} 0 0"/><geometry><box size="{t} {w} {h}"/></geometry>
      <material name="palm{i}"><color rgba="0.3 0.4 0.8 1"/></material>
    </visual>
  </link>"""


@dataclass(frozen=True)
class BulletSettings:
    """Numerical and rig settings of :class:`BulletBackend` (SI units)."""

    stability_margin: float = 0.8
    """The default step is this fraction of the largest stable step (r_max of the object's
    damping ratio, see the module docstring)."""
    max_dt_s: float = 1.0 / 240.0
    """Cap on the default step, s (soft, light objects would otherwise get long steps)."""
    bending_fraction: float = 0.25
    """Bullet bending-spring stiffness as a fraction of k (design.md measured with k/4)."""
    collision_margin_m: float = 0.001
    """Soft-body collision margin, m: the palms and ground stop this far from the nodes."""
    palm_lateral_friction: float = 1.0
    """Palm lateralFriction; the soft frictionCoeff is spec.friction divided by it."""
    ground_lateral_friction: float = 1.0
    """Ground lateralFriction (ground-object coefficient = it x the soft frictionCoeff)."""
    ground_half_thickness_m: float = 0.005
    """Half thickness of the static ground box (design.md: a GEOM_PLANE makes soft bodies
    float)."""
    ground_half_width_m: float = 0.5
    """Half extent of the ground box along x and y, m."""
    palm_mass_kg: float = 0.5
    """Mass of each palm link, kg. Bullet resolves the soft contact after the joint motors,
    so position control yields about F dt^2 / m_palm per step: measured 0.1 mm at 55 N with
    0.5 kg (0.7 mm with 0.1 kg), i.e. the displacement mode is ~m_palm / dt^2 stiff."""
    palm_thickness_m: float = 0.01
    """Palm plate thickness along x, m."""
    palm_width_m: float = 0.2
    """Palm extent along y, m."""
    palm_height_m: float = 0.2
    """Palm extent along z, m."""
    palm_bottom_z_m: float = -0.005
    """Height of the palm's lower edge with the lift at 0 (palms do not collide with the
    ground, so they may reach below the object's lowest nodes)."""
    palm_travel_m: float = 0.3
    """Palm joints move within +-this along x; beyond it the simulation counts as diverged."""
    palm_cross_tolerance_m: float = 0.005
    """A palm face further than this past x = 0 towards the other side counts as diverged."""
    palm_damping_n_s_per_m: float = 40.0
    """c in the force-mode command F - c v: damps the palm against the soft contact, and
    sets a free palm's closing speed F / c (so close to touch in displacement mode first)."""
    palm_position_force_n: float = 1000.0
    """Force cap of the palms' position control (displacement mode and holding)."""
    palm_position_gain: float = 1.0
    """positionGain of the palms' POSITION_CONTROL."""
    palm_velocity_gain: float = 1.0
    """velocityGain of the palms' POSITION_CONTROL."""
    open_clearance_m: float = 0.005
    """Clearance between each palm face and the object when the rig opens at reset, m."""
    lift_mass_kg: float = 1.0
    """Mass of the lift carriage, kg."""
    lift_force_n: float = 10000.0
    """Force cap of the lift's POSITION_CONTROL: far above any load, so it is stiff."""
    lift_position_gain: float = 0.3
    """positionGain of the lift's POSITION_CONTROL."""
    lift_velocity_gain: float = 1.0
    """velocityGain of the lift's POSITION_CONTROL."""
    lift_range_m: float = 1.0
    """The lift joint moves within +-this along z, m."""
    joint_max_velocity_m_s: float = 10.0
    """URDF velocity limit of the rig's joints, m/s."""
    force_filter_tau_s: float = 0.02
    """Time constant of the exponential moving average on contact forces, s."""
    ground_filter_tau_s: float = 0.05
    """Time constant of the ground force's moving average, s: longer than the palms', as
    an undamped object keeps ringing on the ground by +-5% (measured)."""
    settle_s: float = 0.15
    """Simulated time reset() lets the object settle on the ground, s."""
    check_interval_s: float = 0.01
    """Divergence checks run at least this often in simulated time, s (<= 0.05)."""
    max_node_speed_m_s: float = 5.0
    """A node faster than this counts as a blow-up (design.md: first sign, > ~5 m/s)."""
    max_bbox_growth: float = 1.5
    """A bounding-box extent above this multiple of its start counts as a blow-up."""

    def __post_init__(self) -> None:
        for f in fields(self):
            bounds = _SETTINGS_BOUNDS.get(f.name, _POSITIVE)
            check_range(f.name, getattr(self, f.name), bounds)


_SETTINGS_BOUNDS: dict[str, tuple[float, float, bool, bool]] = {
    "stability_margin": (0.0, 1.0, False, True),
    "max_dt_s": (0.0, 0.01, False, True),
    "bending_fraction": (0.0, 1.0, True, True),
    "palm_lateral_friction": (0.0, 10.0, False, True),
    "ground_lateral_friction": (0.0, 10.0, True, True),
    "palm_bottom_z_m": (-1.0, 1.0, True, True),
    "palm_cross_tolerance_m": _NON_NEGATIVE,
    "palm_damping_n_s_per_m": _NON_NEGATIVE,
    "palm_position_gain": (0.0, 1.0, False, True),
    "palm_velocity_gain": (0.0, 1.0, True, True),
    "lift_position_gain": (0.0, 1.0, False, True),
    "lift_velocity_gain": (0.0, 1.0, True, True),
    "settle_s": _NON_NEGATIVE,
    "check_interval_s": (0.0, 0.05, False, True),
    "max_bbox_growth": (1.0, math.inf, False, False),
}


@contextlib.contextmanager
def _silence_stdout() -> Iterator[None]:
    """Point file descriptor 1 at /dev/null: Bullet's C code prints ``Nodes: … Links: …``
    on every loadSoftBody (design.md), which Python's sys.stdout cannot catch."""
    sys.stdout.flush()
    libc = ctypes.CDLL(None)
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        libc.fflush(None)  # the C library buffers printf output when stdout is a pipe
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


def _box_inertia(mass: float, a: float, b: float, c: float) -> tuple[float, float, float]:
    return (
        mass * (b * b + c * c) / 12.0,
        mass * (a * a + c * c) / 12.0,
        mass * (a * a + b * b) / 12.0,
    )


def damping_ratio(lat: Lattice) -> float:
    """zeta = mu / (2 sqrt(k m_node)) of one particle on one of its springs."""
    return lat.spring_damping_n_s_per_m / (
        2.0 * math.sqrt(lat.spring_stiffness_n_per_m * lat.particle_mass_kg)
    )


def max_stable_ratio(zeta: float) -> float:
    """Largest r = dt sqrt(k / m_node) measured stable at damping ratio ``zeta``
    (linear between the measured points of ``STABLE_RATIO_TABLE``, flat beyond them)."""
    z, r = zip(*STABLE_RATIO_TABLE, strict=True)
    return float(np.interp(zeta, z, r))


def max_stable_dt_s(lat: Lattice) -> float:
    """Largest timestep, s, this backend accepts for ``lat`` (see the module docstring)."""
    omega = math.sqrt(lat.spring_stiffness_n_per_m / lat.particle_mass_kg)
    return max_stable_ratio(damping_ratio(lat)) / omega


class BulletBackend:
    """The two-palm rig in a PyBullet deformable world (implements ``GraspBackend``).

    Args:
        settings: numerical and rig settings (defaults: :class:`BulletSettings`).
        dt_s: timestep, s; ``None`` picks ``stability_margin`` times the largest stable step
            (:func:`max_stable_dt_s`, capped at ``max_dt_s``) for each object at ``reset``.
            An explicit step above the largest stable one makes ``reset`` raise
            ``ValueError`` before any step.
        gui: open a PyBullet GUI window instead of the headless DIRECT connection.
        record: keep per-step records (see :attr:`records`).

    Commands (``squeeze_force``, ``squeeze_gap``, ``lift_to``, ``open_palms``) only set what
    the actuators do; ``advance`` simulates. Every method that steps raises
    ``SimulationDiverged`` within ``check_interval_s`` of simulated time of a blow-up.

    Beyond ``GraspBackend``: :attr:`records`, :meth:`node_positions`,
    :meth:`effective_friction`, :meth:`render_rgb`, :meth:`segmentation` with
    :attr:`object_id` and :attr:`rig_id`, :attr:`client`, :meth:`cache_key`; usable as a
    context manager.
    """

    def __init__(
        self,
        settings: BulletSettings | None = None,
        dt_s: float | None = None,
        gui: bool = False,
        record: bool = False,
    ) -> None:
        self.settings = settings or BulletSettings()
        if dt_s is not None:
            check_range("dt_s", dt_s, (0.0, self.settings.max_dt_s, False, True))
        self._requested_dt_s = dt_s
        # Tests inject a blow-up by forcing a step past the stability bound.
        self._unchecked_dt_s: float | None = None
        self._gui = bool(gui)
        self.record = bool(record)
        with _silence_stdout():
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
        bound for this object.
        """
        lat = discretize(spec) if lattice is None else lattice
        if lat.spec != spec:
            raise ValueError("lattice.spec differs from spec; pass the lattice of this spec")
        self._dt_s = self._choose_dt(lat)
        c = self.client
        s = self.settings
        c.resetSimulation(p.RESET_USE_DEFORMABLE_WORLD)
        c.setGravity(0.0, 0.0, -GRAVITY_M_S2)
        # numSubSteps stays 1: substeps divide the palms' torque command (design.md).
        c.setPhysicsEngineParameter(fixedTimeStep=self._dt_s, numSubSteps=1)
        self._spec, self._lattice = spec, lat
        self._build_ground()
        self._build_soft(lat)
        self._build_rig()
        self._bind_hot_calls()
        self._step_count = 0
        self._mode = "hold"
        self._palm_hold_x = (0.0, 0.0)
        self._force_cmd_n = 0.0
        self._force_t0_s = 0.0
        self._force_ramp_s = 0.0
        self._gap_from_x = (0.0, 0.0)
        self._gap_t0_s = 0.0
        self._gap_duration_s = 0.0
        self._lift_from_m = 0.0
        self._lift_to_m = 0.0
        self._lift_t0_s = 0.0
        self._lift_duration_s = 1.0
        self._palm_force = (0.0, 0.0)
        self._palm_raw = (0.0, 0.0)
        self._ground_force = 0.0
        self._ground_sum = 0.0
        self._ema = self._dt_s / (s.force_filter_tau_s + self._dt_s)
        self._ground_ema = self._dt_s / (s.ground_filter_tau_s + self._dt_s)
        self._check_every = max(1, int(s.check_interval_s / self._dt_s))
        self._records = {}
        pts = self._read_nodes()
        self._start_extent = np.maximum(pts.max(axis=0) - pts.min(axis=0), lat.alpha_m)
        self._last_check_pts = pts
        self._last_check_step = 0
        self.open_palms(float(pts[:, 0].max() - pts[:, 0].min()) + 2.0 * s.open_clearance_m)
        # Settle; the scale reading is the mean over the second half (the landing transient
        # is over, an undamped object still rings +-5%), and seeds the ground filter.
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
        largest = max_stable_dt_s(lat)
        if self._requested_dt_s is None:
            return min(s.max_dt_s, s.stability_margin * largest)
        if self._requested_dt_s > largest:
            omega = math.sqrt(lat.spring_stiffness_n_per_m / lat.particle_mass_kg)
            raise ValueError(
                f"dt_s={self._requested_dt_s:g} gives r = dt*sqrt(k/m_node) ="
                f" {self._requested_dt_s * omega:.3g} for this object (k="
                f"{lat.spring_stiffness_n_per_m:g} N/m, m_node={lat.particle_mass_kg:.3g} kg,"
                f" damping ratio {damping_ratio(lat):.3g}), above the stable"
                f" r_max={largest * omega:.3g}; the largest stable dt is {largest:.4g} s"
            )
        return float(self._requested_dt_s)

    def _build_ground(self) -> None:
        c, s = self.client, self.settings
        half = [s.ground_half_width_m, s.ground_half_width_m, s.ground_half_thickness_m]
        shape = c.createCollisionShape(p.GEOM_BOX, halfExtents=half)
        self._ground = c.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=shape,
            basePosition=[0.0, 0.0, -s.ground_half_thickness_m],
        )
        c.changeDynamics(self._ground, -1, lateralFriction=s.ground_lateral_friction)

    def _build_soft(self, lat: Lattice) -> None:
        c, s = self.client, self.settings
        spec = lat.spec
        vtk = lat.to_vtk_tetra(self._tmpdir / "object.vtk")
        k = lat.spring_stiffness_n_per_m
        self._soft_friction = spec.friction / s.palm_lateral_friction
        with _silence_stdout():
            # Raised by the collision margin, the nodes start at rest just touching the
            # ground, so the object does not drop onto it.
            self._soft = c.loadSoftBody(
                str(vtk),
                basePosition=[0.0, 0.0, s.collision_margin_m],
                mass=spec.mass_kg,
                useMassSpring=1,
                useBendingSprings=1,
                springElasticStiffness=k,
                springDampingStiffness=lat.spring_damping_n_s_per_m,
                springDampingAllDirections=0,
                springBendingStiffness=s.bending_fraction * k,
                useNeoHookean=0,
                useSelfCollision=0,
                useFaceContact=1,
                frictionCoeff=self._soft_friction,
                collisionMargin=s.collision_margin_m,
            )
        if self._soft < 0:
            raise RuntimeError(f"pybullet.loadSoftBody failed on {vtk}")
        n = c.getMeshData(self._soft, flags=p.MESH_DATA_SIMULATION_MESH)[0]
        if n != lat.num_particles:
            raise RuntimeError(f"soft body has {n} nodes, lattice {lat.num_particles}")

    def _rig_urdf_text(self) -> str:
        s = self.settings
        t, w, h = s.palm_thickness_m, s.palm_width_m, s.palm_height_m
        ixx, iyy, izz = _box_inertia(s.palm_mass_kg, t, w, h)
        lift_i = _box_inertia(s.lift_mass_kg, w, w, w)[0]
        palms = "\n".join(
            _PALM_URDF.format(
                i=i,
                zc=s.palm_bottom_z_m + h / 2.0,
                lo=-s.palm_travel_m,
                hi=s.palm_travel_m,
                effort=s.palm_position_force_n,
                vmax=s.joint_max_velocity_m_s,
                ox=-t / 2.0 if i == 0 else t / 2.0,  # the link origin is the contact face
                mass=s.palm_mass_kg,
                ixx=ixx,
                iyy=iyy,
                izz=izz,
                t=t,
                w=w,
                h=h,
            )
            for i in (0, 1)
        )
        return _RIG_URDF.format(
            lift_lo=-s.lift_range_m,
            lift_hi=s.lift_range_m,
            lift_force=s.lift_force_n,
            vmax=s.joint_max_velocity_m_s,
            lift_mass=s.lift_mass_kg,
            lift_i=lift_i,
            palms=palms,
        )

    def _build_rig(self) -> None:
        c, s = self.client, self.settings
        path = self._tmpdir / "rig.urdf"
        path.write_text(self._rig_urdf_text())
        self._rig = c.loadURDF(str(path), useFixedBase=True)
        for j in (_LIFT, *_PALMS):
            c.changeDynamics(self._rig, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0)
            # Friction in its own call: combined with damping it is silently dropped.
            c.changeDynamics(self._rig, j, lateralFriction=s.palm_lateral_friction)
            got = c.getDynamicsInfo(self._rig, j)[1]
            if not math.isclose(got, s.palm_lateral_friction, rel_tol=_FRICTION_RTOL):
                raise RuntimeError(
                    f"palm lateralFriction reads back {got!r}, set {s.palm_lateral_friction!r}"
                )
        for j in (-1, _LIFT, *_PALMS):
            c.setCollisionFilterPair(self._rig, self._ground, j, -1, enableCollision=0)

    def _bind_hot_calls(self) -> None:
        """Look the per-step calls up once: BulletClient builds a new partial per access."""
        c = self.client
        self._step_sim = c.stepSimulation
        self._joint_states = c.getJointStates
        self._motor = c.setJointMotorControl2
        self._motor_array = c.setJointMotorControlArray
        self._contacts = c.getContactPoints
        self._mesh = c.getMeshData

    def cache_key(self) -> str:
        """Everything besides the object that changes results: the procedures' oracle cache
        keys on it."""
        dt = "auto" if self._requested_dt_s is None else repr(self._requested_dt_s)
        return f"BulletBackend(pybullet={p.getAPIVersion()}, dt={dt}, {self.settings!r})"

    def effective_friction(self) -> float:
        """Palm-object friction coefficient as Bullet combines it: the soft body's
        frictionCoeff times the palm's lateralFriction read back with getDynamicsInfo."""
        self._require_reset()
        palm = self.client.getDynamicsInfo(self._rig, _PALM0)[1]
        return float(self._soft_friction * palm)

    # -- commands ---------------------------------------------------------------------------
    def open_palms(self, gap_m: float | np.ndarray) -> None:
        """Put the palms at ``gap_m`` apart, symmetric about x = 0, held by position control."""
        self._require_reset()
        gap = float(as_batch(gap_m, 1, "gap_m")[0])
        self._check_gap(gap, "gap_m")
        x = self._joint_x_for_gap(gap)
        for j, xj in zip(_PALMS, x, strict=True):
            self.client.resetJointState(self._rig, j, xj, 0.0)
        self._palm_hold_x = x
        self._mode = "hold"

    def squeeze_force(self, force_n: float | np.ndarray, ramp_s: float) -> None:
        """Force mode: each palm pushes inward with ``force_n``, ramped in over ``ramp_s``."""
        self._require_reset()
        force = float(as_batch(force_n, 1, "force_n")[0])
        check_range("force_n", force, _NON_NEGATIVE)
        check_range("ramp_s", ramp_s, _NON_NEGATIVE)
        if self._mode != "force":
            # Under position control a touching palm leaves each step with the outward
            # velocity of Bullet's penetration correction (0.06 m/s measured at first
            # touch), which the motor cancels on the next step. Handing over to force mode,
            # nothing would cancel it and the palm would fly off the object: start at rest.
            c = self.client
            for j in _PALMS:
                c.resetJointState(self._rig, j, c.getJointState(self._rig, j)[0], 0.0)
            # The default velocity motor would fight the torque: disable it once.
            self._motor_array(self._rig, _PALMS, p.VELOCITY_CONTROL, forces=(0.0, 0.0))
        self._mode = "force"
        self._force_cmd_n = force
        self._force_t0_s = self.time_s
        self._force_ramp_s = float(ramp_s)

    def squeeze_gap(self, gap_m: float | np.ndarray, rate_m_s: float) -> None:
        """Displacement mode: close (or open) the gap to ``gap_m`` at ``rate_m_s``, then hold
        the palms there stiffly under position control."""
        self._require_reset()
        gap = float(as_batch(gap_m, 1, "gap_m")[0])
        self._check_gap(gap, "gap_m")
        check_range("rate_m_s", rate_m_s, _POSITIVE)
        x0, x1 = (float(v) for v in self._joint_positions()[1:])
        self._gap_from_x = (x0, x1)
        t0, t1 = self._palm_hold_x = self._joint_x_for_gap(gap)
        # Each palm moves linearly to its target; the gap closes at rate_m_s (or, if the
        # palms sit off-centre, the slower palm sets the pace so neither moves faster).
        travel = max(abs((t1 - t0) - (x1 - x0)), 2.0 * abs(t0 - x0), 2.0 * abs(t1 - x1))
        self._gap_t0_s = self.time_s
        self._gap_duration_s = travel / float(rate_m_s)
        self._mode = "gap"

    def lift_to(self, height_m: float | np.ndarray, duration_s: float) -> None:
        """Raise the lift from its current target to ``height_m`` along ``lift_profile``."""
        self._require_reset()
        height = float(as_batch(height_m, 1, "height_m")[0])
        check_range(
            "height_m",
            height,
            (-self.settings.lift_range_m, self.settings.lift_range_m, True, True),
        )
        check_range("duration_s", duration_s, _POSITIVE)
        self._lift_from_m = self._lift_target(self.time_s)[0]
        self._lift_to_m = height
        self._lift_t0_s = self.time_s
        self._lift_duration_s = float(duration_s)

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
        check_range(name, gap, (0.0, 2.0 * self.settings.palm_travel_m, False, True))

    # -- stepping ---------------------------------------------------------------------------
    def advance(self, duration_s: float) -> Sensors:
        """Simulate ``duration_s`` (rounded up to whole steps); return the sensors after it."""
        self._require_reset()
        check_range("duration_s", duration_s, _NON_NEGATIVE)
        n = math.ceil(duration_s / self._dt_s - 1e-9)
        for _ in range(n):
            self._one_step()
        return self.sensors()

    def _lift_target(self, t: float) -> tuple[float, float]:
        """Lift target position (m) and velocity (m/s) at time ``t`` along lift_profile."""
        tau = t - self._lift_t0_s
        T = self._lift_duration_s
        if tau >= T:
            return self._lift_to_m, 0.0
        if tau <= 0.0:
            return self._lift_from_m, 0.0
        dist = self._lift_to_m - self._lift_from_m
        s = tau / T
        # d/dt of lift_profile's 10 s^3 - 15 s^4 + 6 s^5, fed forward as target velocity.
        v = dist / T * (30.0 * s * s - 60.0 * s**3 + 30.0 * s**4)
        return self._lift_from_m + float(lift_profile(tau, dist, T)), v

    def _one_step(self) -> None:
        s = self.settings
        rig = self._rig
        t_next = (self._step_count + 1) * self._dt_s
        z, vz = self._lift_target(t_next)
        self._motor(
            rig,
            _LIFT,
            p.POSITION_CONTROL,
            targetPosition=z,
            targetVelocity=vz,
            force=s.lift_force_n,
            positionGain=s.lift_position_gain,
            velocityGain=s.lift_velocity_gain,
        )
        if self._mode == "force":
            _, st0, st1 = self._joint_states(rig, _JOINTS)
            ramp = self._force_ramp_s
            frac = 1.0 if ramp <= 0.0 else min((t_next - self._force_t0_s) / ramp, 1.0)
            f = frac * self._force_cmd_n
            c_damp = s.palm_damping_n_s_per_m
            # Torque commands add up until the next step: send exactly one per step.
            self._motor_array(
                rig,
                _PALMS,
                p.TORQUE_CONTROL,
                forces=(f - c_damp * st0[1], -f - c_damp * st1[1]),
            )
        else:
            x, v = self._palm_targets(t_next)
            self._motor_array(
                rig,
                _PALMS,
                p.POSITION_CONTROL,
                targetPositions=x,
                targetVelocities=v,
                forces=(s.palm_position_force_n, s.palm_position_force_n),
                positionGains=(s.palm_position_gain, s.palm_position_gain),
                velocityGains=(s.palm_velocity_gain, s.palm_velocity_gain),
            )
        self._step_sim()
        self._step_count += 1
        self._sense_contacts()
        if self.record:
            self._record_step()
        if self._step_count - self._last_check_step >= self._check_every:
            self._check_divergence(self._read_nodes())

    def _palm_targets(self, t: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """Palm target positions (m) and velocities (m/s) outside force mode."""
        if self._mode != "gap" or t - self._gap_t0_s >= self._gap_duration_s:
            return self._palm_hold_x, (0.0, 0.0)
        T = self._gap_duration_s
        frac = (t - self._gap_t0_s) / T
        (a0, a1), (b0, b1) = self._gap_from_x, self._palm_hold_x
        x = (a0 + frac * (b0 - a0), a1 + frac * (b1 - a1))
        return x, ((b0 - a0) / T, (b1 - a1) / T)

    def _sense_contacts(self) -> None:
        # Plain floats: this runs every step, and numpy's per-call overhead would dominate.
        raw0 = raw1 = 0.0
        for cp in self._contacts(self._rig, self._soft):
            if cp[_CONTACT_LINK_A] == _PALM0:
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
        return np.array([st[0] for st in self._joint_states(self._rig, (_LIFT, *_PALMS))])

    def _check_divergence(self, pts: np.ndarray) -> None:
        s = self.settings
        t = self.time_s
        elapsed = (self._step_count - self._last_check_step) * self._dt_s
        if self.record:
            r = self._records
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            r.setdefault("check_time_s", []).append(t)
            r.setdefault("lowest_z_m", []).append(lo[2])
            r.setdefault("centroid_m", []).append(pts.mean(axis=0))
            r.setdefault("bbox_min_m", []).append(lo)
            r.setdefault("bbox_max_m", []).append(hi)
        if not np.all(np.isfinite(pts)):
            raise SimulationDiverged(t, "non-finite node coordinates")
        if elapsed > 0:
            speed = float(np.max(np.linalg.norm(pts - self._last_check_pts, axis=1))) / elapsed
            if speed > s.max_node_speed_m_s:
                raise SimulationDiverged(
                    t, f"node speed {speed:.3g} m/s above {s.max_node_speed_m_s:g} m/s"
                )
        growth = float(np.max((pts.max(axis=0) - pts.min(axis=0)) / self._start_extent))
        if growth > s.max_bbox_growth:
            raise SimulationDiverged(
                t, f"bounding box grew {growth:.3g}x its start, above {s.max_bbox_growth:g}x"
            )
        x = self._joint_positions()[1:]
        tol = s.palm_cross_tolerance_m
        limit = s.palm_travel_m
        if not (-limit <= x[0] <= tol and -tol <= x[1] <= limit and np.all(np.isfinite(x))):
            raise SimulationDiverged(
                t,
                f"palms at x = ({x[0]:.4g}, {x[1]:.4g}) m left their range [-{limit:g},"
                f" {tol:g}] and [-{tol:g}, {limit:g}] m",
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

    def node_positions(self) -> np.ndarray:
        """(N, 3) current soft-body node positions in lattice order, m."""
        self._require_reset()
        return self._read_nodes()

    # -- rendering --------------------------------------------------------------------------
    def _camera_image(self, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        self._require_reset()
        for name, v in (("width", width), ("height", height)):
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name}={v!r} must be a positive integer of pixels")
        c = self.client
        pts = self._read_nodes()
        target = pts.mean(axis=0)
        size = float(np.max(pts.max(axis=0) - pts.min(axis=0)))
        view = c.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=target.tolist(),
            distance=_CAMERA_DISTANCE_SIZES * size,
            yaw=_CAMERA_YAW_DEG,
            pitch=_CAMERA_PITCH_DEG,
            roll=0.0,
            upAxisIndex=2,
        )
        proj = c.computeProjectionMatrixFOV(
            fov=_CAMERA_FOV_DEG,
            aspect=width / height,
            nearVal=_CAMERA_NEAR_SIZES * size,
            farVal=_CAMERA_FAR_SIZES * size,
        )
        _, _, rgba, _, seg = c.getCameraImage(
            int(width), int(height), view, proj, renderer=p.ER_TINY_RENDERER
        )
        rgb = np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))[:, :, :3]
        mask = np.reshape(np.asarray(seg, dtype=np.int64), (height, width))
        return np.ascontiguousarray(rgb), mask

    def render_rgb(self, width: int = 320, height: int = 240) -> np.ndarray:
        """An (height, width, 3) uint8 view of the object and palms (TinyRenderer, which
        works in DIRECT mode)."""
        return self._camera_image(width, height)[0]

    def segmentation(self, width: int = 320, height: int = 240) -> np.ndarray:
        """(height, width) body ids seen from the ``render_rgb`` camera (-1: background);
        compare with :attr:`object_id` and :attr:`rig_id`."""
        return self._camera_image(width, height)[1]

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


# Camera of render_rgb, in multiples of the object's largest extent: close enough that the
# object fills much of the frame, with both palm faces in view.
_CAMERA_DISTANCE_SIZES = 4.0
_CAMERA_NEAR_SIZES = 0.1
_CAMERA_FAR_SIZES = 40.0
_CAMERA_YAW_DEG = 0.0  # looking along +y, between the palms (they face along x)
_CAMERA_PITCH_DEG = -25.0
_CAMERA_FOV_DEG = 60.0
