"""The PyBullet world of the rig: what reset builds and the blow-up check.

A static ground box, the object as a mass-spring soft body (the lattice's tetrahedral VTK
export), and a fixed-base rig: a stiff prismatic lift along z carrying two flat palms on
prismatic joints along x. Plus the blow-up check of that world (its camera:
``bullet_camera.py``).

Parameter mapping (ObjectSpec -> Bullet, :func:`build_soft`):
    spring_stiffness_n_per_m k  -> springElasticStiffness = k (every tet edge is one spring);
        Bullet's own bending springs (nodes two links apart) get ``bending_fraction * k``.
    spring_damping_n_s_per_m mu -> springDampingStiffness = mu with
        springDampingAllDirections=0: Bullet then damps the relative velocity projected on
        the spring direction, mu (v_rel . d_hat) d_hat, which is the paper's Kelvin term.
    mass_kg                     -> loadSoftBody(mass=...) is the total mass, shared equally
        by the nodes as the lattice's particle_mass_kg (the resting ground force reads m g).
    friction mu_f               -> Bullet multiplies the soft body's frictionCoeff by the
        palm's lateralFriction; the palm keeps ``palm_lateral_friction`` and the soft body
        gets mu_f / palm_lateral_friction, so the effective palm-object coefficient is mu_f.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from softgrasp.envs.model.lattice import Lattice
from softgrasp.envs.physics.base import GRAVITY_M_S2, DivergenceLimits, SimulationDiverged
from softgrasp.envs.physics.bullet.quiet import BulletClient, silence_stdout
from softgrasp.envs.physics.bullet.quiet import pybullet as p
from softgrasp.envs.physics.bullet.settings import BulletSettings
from softgrasp.envs.physics.bullet.stiffness import bullet_constants

# Joint indices of the rig URDF below (lift first, then the -x palm, then the +x palm).
LIFT, PALM0, PALM1 = 0, 1, 2
PALMS = (PALM0, PALM1)
JOINTS = (LIFT, PALM0, PALM1)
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


def _box_inertia(mass: float, a: float, b: float, c: float) -> tuple[float, float, float]:
    return (
        mass * (b * b + c * c) / 12.0,
        mass * (a * a + c * c) / 12.0,
        mass * (a * a + b * b) / 12.0,
    )


def build_ground(c: BulletClient, s: BulletSettings) -> int:
    """The static ground box, its top face at z = 0; returns its body id."""
    half = [s.ground_half_width_m, s.ground_half_width_m, s.ground_half_thickness_m]
    shape = c.createCollisionShape(p.GEOM_BOX, halfExtents=half)
    ground = c.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=shape,
        basePosition=[0.0, 0.0, -s.ground_half_thickness_m],
    )
    c.changeDynamics(ground, -1, lateralFriction=s.ground_lateral_friction)
    return ground


def build_soft(c: BulletClient, s: BulletSettings, lat: Lattice, tmpdir: Path) -> tuple[int, float]:
    """Load ``lat`` as a mass-spring soft body; returns (body id, its frictionCoeff)."""
    spec = lat.spec
    vtk = lat.to_vtk_tetra(tmpdir / "object.vtk")
    k, mu = bullet_constants(lat, s.bending_fraction, s.damping_map)
    friction = spec.friction / s.palm_lateral_friction
    with silence_stdout():
        # Raised by the collision margin, the nodes start at rest just touching the
        # ground, so the object does not drop onto it.
        soft = c.loadSoftBody(
            str(vtk),
            basePosition=[0.0, 0.0, s.collision_margin_m],
            mass=spec.mass_kg,
            useMassSpring=1,
            useBendingSprings=1,
            springElasticStiffness=k,
            springDampingStiffness=mu,
            springDampingAllDirections=0,
            springBendingStiffness=s.bending_fraction * k,
            useNeoHookean=0,
            useSelfCollision=0,
            useFaceContact=1,
            frictionCoeff=friction,
            collisionMargin=s.collision_margin_m,
        )
    if soft < 0:
        raise RuntimeError(f"pybullet.loadSoftBody failed on {vtk}")
    n = c.getMeshData(soft, flags=p.MESH_DATA_SIMULATION_MESH)[0]
    if n != lat.num_particles:
        raise RuntimeError(f"soft body has {n} nodes, lattice {lat.num_particles}")
    return soft, friction


def rig_urdf_text(s: BulletSettings) -> str:
    """The URDF of the lift and the two palms."""
    t, w, h = s.palm_thickness_m, s.palm_width_m, s.palm_height_m
    ixx, iyy, izz = _box_inertia(s.palm_mass_kg, t, w, h)
    lift_i = _box_inertia(s.lift_mass_kg, w, w, w)[0]
    stop = s.palm_min_gap_m / 2.0 + s.collision_margin_m
    palms = "\n".join(
        _PALM_URDF.format(
            i=i,
            zc=s.palm_bottom_z_m + h / 2.0,
            # Each palm stays on its own side, its face at least palm_min_gap_m / 2 from
            # the middle (the link origin is the joint; the face sits a margin inward).
            lo=-s.palm_travel_m if i == 0 else stop,
            hi=-stop if i == 0 else s.palm_travel_m,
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


def build_rig(c: BulletClient, s: BulletSettings, ground: int, tmpdir: Path) -> int:
    """Load the rig (it does not collide with the ground); returns its body id."""
    path = tmpdir / "rig.urdf"
    path.write_text(rig_urdf_text(s))
    rig = c.loadURDF(str(path), useFixedBase=True)
    for j in (LIFT, *PALMS):
        c.changeDynamics(rig, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0)
        # Friction in its own call: combined with damping it is silently dropped.
        c.changeDynamics(rig, j, lateralFriction=s.palm_lateral_friction)
        got = c.getDynamicsInfo(rig, j)[1]
        if not math.isclose(got, s.palm_lateral_friction, rel_tol=_FRICTION_RTOL):
            raise RuntimeError(
                f"palm lateralFriction reads back {got!r}, set {s.palm_lateral_friction!r}"
            )
    for j in (-1, LIFT, *PALMS):
        c.setCollisionFilterPair(rig, ground, j, -1, enableCollision=0)
    return rig


class World(NamedTuple):
    """Body ids of what :func:`build_world` built, and the soft body's frictionCoeff."""

    ground: int
    soft: int
    soft_friction: float
    rig: int


def build_world(c: BulletClient, s: BulletSettings, lat: Lattice, dt_s: float,
                tmpdir: Path) -> World:
    """Reset ``c`` to a deformable world stepping at ``dt_s`` under gravity, with the ground,
    ``lat`` as a soft body at rest on it, and the rig (files go to ``tmpdir``)."""
    c.resetSimulation(p.RESET_USE_DEFORMABLE_WORLD)
    c.setGravity(0.0, 0.0, -GRAVITY_M_S2)
    # numSubSteps stays 1: substeps divide the palms' torque command.
    c.setPhysicsEngineParameter(fixedTimeStep=dt_s, numSubSteps=1)
    ground = build_ground(c, s)
    soft, friction = build_soft(c, s, lat, tmpdir)
    return World(ground, soft, friction, build_rig(c, s, ground, tmpdir))


def bounding_radius_m(pts: np.ndarray) -> float:
    """Largest distance of the nodes ``pts`` (N, 3) from their centroid, m."""
    return float(np.max(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))


def check_divergence(
    t: float,
    pts: np.ndarray,
    last_pts: np.ndarray,
    elapsed_s: float,
    start_radius_m: float,
    palm_x: np.ndarray,
    limits: DivergenceLimits,
    palm_travel_m: float,
    palm_cross_tolerance_m: float,
) -> None:
    """Raise ``SimulationDiverged`` (at time ``t``) if the nodes ``pts`` (N, 3) are not
    finite, moved faster than allowed since ``last_pts`` ``elapsed_s`` ago, or spread
    beyond ``max_bbox_growth`` times ``start_radius_m`` from their centroid; or if a palm
    joint (``palm_x``) left its range: within the travel on its own side, at most the
    tolerance across.

    The spread is the bounding sphere about the centroid, not the axis-aligned box: a flat
    object that topples between the palms turns its thin side up (an ellipsoid 28 mm thick
    along y grew a 2.6x y-extent that way, a false blow-up), and a rotation leaves the
    sphere as it was. A real blow-up throws nodes out of it."""
    if not np.all(np.isfinite(pts)):
        raise SimulationDiverged(t, "non-finite node coordinates")
    if elapsed_s > 0:
        speed = float(np.max(np.linalg.norm(pts - last_pts, axis=1))) / elapsed_s
        if speed > limits.max_node_speed_m_s:
            raise SimulationDiverged(
                t, f"node speed {speed:.3g} m/s above {limits.max_node_speed_m_s:g} m/s"
            )
    growth = bounding_radius_m(pts) / start_radius_m
    if growth > limits.max_bbox_growth:
        raise SimulationDiverged(
            t, f"bounding sphere about the centroid grew {growth:.3g}x its start, above"
            f" {limits.max_bbox_growth:g}x"
        )
    tol, limit = palm_cross_tolerance_m, palm_travel_m
    x = palm_x
    if not (-limit <= x[0] <= tol and -tol <= x[1] <= limit and np.all(np.isfinite(x))):
        raise SimulationDiverged(
            t,
            f"palms at x = ({x[0]:.4g}, {x[1]:.4g}) m left their range [-{limit:g},"
            f" {tol:g}] and [-{tol:g}, {limit:g}] m",
        )
