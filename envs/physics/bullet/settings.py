"""Settings of the PyBullet backend, and the largest step it takes for an object.

Stability: with r = dt sqrt(k / m_node) and the damping ratio zeta = mu / (2 sqrt(k m_node)),
the largest stable r grows with zeta (``STABLE_RATIO_TABLE``, measured: docs/measurements.md,
'Bullet stability'): Bullet treats spring damping implicitly, so damping buys step size.
``BulletBackend`` refuses an explicit dt above r_max(zeta) interpolated in the table and by
default steps at ``stability_margin`` of it, capped at ``max_dt_s``. The bounding-box
check catches the slow blow-ups just above the bound, the node speed check the fast ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from softgrasp.envs.model.lattice import Lattice
from softgrasp.envs.physics.base import SHARED_SETTING_BOUNDS, DivergenceLimits
from softgrasp.envs.util.validation import (
    NON_NEGATIVE,
    POSITIVE,
    Bounds,
    check_choice,
    validate_fields,
)

# (damping ratio zeta, largest r = dt sqrt(k / m_node) that held): the last stable r of
# every object of the stability sweep at that zeta (docs/measurements.md, 'Bullet
# stability'; 64 nodes set the zeta = 0 bound).
DAMPING_MAPS = ("per_link", "object")
STABLE_RATIO_TABLE = ((0.0, 0.5), (0.05, 0.7), (0.1, 0.8), (0.2, 1.1))


@dataclass(frozen=True)
class BulletSettings:
    """Numerical and rig settings of ``BulletBackend`` (SI units)."""

    stability_margin: float = 0.8
    """The default step is this fraction of the largest stable step (r_max of the object's
    damping ratio, :func:`max_stable_ratio`)."""
    max_dt_s: float = 1.0 / 240.0
    """Cap on the default step, s (soft, light objects would otherwise get long steps)."""
    bending_fraction: float = 0.25
    """Bullet bending-spring stiffness as a fraction of k (measured with k/4:
    docs/measurements.md, 'Design notes')."""
    damping_map: str = "per_link"
    """How the object's damping becomes Bullet's one ``springDampingStiffness`` mu, which
    Bullet applies to every link, bending links too (``stiffness.bullet_damping_n_s_per_m``):
    "per_link", the lattice's mu/k times Bullet's k (every published Bullet result); "object",
    the mu at which Bullet's own object damping is the Kelvin relation mu/k D of its network
    (docs/bullet_backend.md, 'Which damping Bullet applies')."""
    collision_margin_m: float = 0.001
    """Soft-body collision margin, m: the palms and ground stop this far from the nodes."""
    palm_lateral_friction: float = 1.0
    """Palm lateralFriction; the soft frictionCoeff is spec.friction divided by it."""
    ground_lateral_friction: float = 1.0
    """Ground lateralFriction (ground-object coefficient = it x the soft frictionCoeff)."""
    ground_half_thickness_m: float = 0.005
    """Half thickness of the static ground box (a GEOM_PLANE makes soft bodies float)."""
    ground_half_width_m: float = 0.5
    """Half extent of the ground box along x and y, m."""
    palm_mass_kg: float = 0.5
    """Mass of each palm link, kg. Bullet resolves the soft contact after the joint motors,
    so position control yields about F dt^2 / m_palm per step: the displacement mode is
    ~m_palm / dt^2 stiff (docs/measurements.md, 'Bullet palm compliance')."""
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
    palm_min_gap_m: float = 0.005
    """The palms' mechanical stop: their effective faces come no closer than this, m (joint
    limits). Without it, force-mode palms that lose the object close on nothing and pass
    each other, and palms that flatten a soft object cut through it: both read as a
    blow-up, where the grasp had dropped or crushed the object. 5 mm is above 80% strain
    of the thinnest family object (25 mm)."""
    palm_cross_tolerance_m: float = 0.005
    """A palm face further than this past x = 0 towards the other side counts as diverged."""
    palm_damping_n_s_per_m: float = 10.0
    """c in the force-mode command F - c v: damps the palm against the soft contact, and
    sets a free palm's closing speed F / c (so close to touch in displacement mode first).
    The squeeze settles with the time constant c / k_palm, k_palm the stiffness a palm
    meets: with 40 N s/m that was ~0.2 s on a soft capsule (k_palm ~180 N/m), as long as
    the whole squeeze, so its steady force read 23% of a 2 N command and it slipped at
    forces that hold; 10 reads 102% there and leaves stiff cubes as they were
    (docs/bullet_backend.md, 'Palm damping')."""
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
    """Time constant of the first-order filter on the palm contact forces, s (0: raw)."""
    ground_filter_tau_s: float = 0.05
    """Time constant of the ground force's filter, s: longer than the palms', as an
    undamped object keeps ringing on the ground (docs/measurements.md, 'Bullet sensing')."""
    settle_s: float = 0.15
    """Simulated time reset() lets the object settle on the ground, s."""
    check_interval_s: float = 0.01
    """Divergence checks run at least this often in simulated time, s (<= 0.05)."""
    max_node_speed_m_s: float = 5.0
    """A node faster than this counts as a blow-up (the first sign: docs/measurements.md,
    'Design notes')."""
    max_bbox_growth: float = 1.5
    """Nodes further from their centroid than this multiple of the start's largest distance
    count as a blow-up (a bounding sphere: a toppled object is no blow-up)."""

    def __post_init__(self) -> None:
        check_choice("damping_map", self.damping_map, DAMPING_MAPS)
        validate_fields(self, {name: _SETTINGS_BOUNDS.get(name, POSITIVE)
                               for name in self.__dataclass_fields__ if name != "damping_map"})

    @property
    def divergence(self) -> DivergenceLimits:
        return DivergenceLimits(self.max_node_speed_m_s, self.max_bbox_growth)


# Fields not named here must be positive.
_SETTINGS_BOUNDS: dict[str, Bounds] = {
    **SHARED_SETTING_BOUNDS,
    "stability_margin": Bounds(0.0, 1.0, low_inclusive=False),
    "max_dt_s": Bounds(0.0, 0.01, low_inclusive=False),
    "bending_fraction": Bounds(0.0, 1.0),
    "palm_lateral_friction": Bounds(0.0, 10.0, low_inclusive=False),
    "ground_lateral_friction": Bounds(0.0, 10.0),
    "palm_bottom_z_m": Bounds(-1.0, 1.0),
    "palm_cross_tolerance_m": NON_NEGATIVE,
    "palm_damping_n_s_per_m": NON_NEGATIVE,
    "palm_position_gain": Bounds(0.0, 1.0, low_inclusive=False),
    "palm_velocity_gain": Bounds(0.0, 1.0),
    "lift_position_gain": Bounds(0.0, 1.0, low_inclusive=False),
    "lift_velocity_gain": Bounds(0.0, 1.0),
    "ground_filter_tau_s": SHARED_SETTING_BOUNDS["force_filter_tau_s"],
    "check_interval_s": Bounds(0.0, 0.05, low_inclusive=False),
}


def damping_ratio(lat: Lattice, k_mu: tuple[float, float] | None = None) -> float:
    """zeta = mu / (2 sqrt(k m_node)) of one particle on one of its springs; ``k_mu`` is
    Bullet's (k, mu) (``stiffness.bullet_constants``), default the lattice's own."""
    k, mu = k_mu or (lat.spring_stiffness_n_per_m, lat.spring_damping_n_s_per_m)
    return mu / (2.0 * math.sqrt(k * lat.particle_mass_kg))


def max_stable_ratio(zeta: float) -> float:
    """Largest r = dt sqrt(k / m_node) measured stable at damping ratio ``zeta``
    (linear between the measured points of ``STABLE_RATIO_TABLE``, flat beyond them)."""
    z, r = zip(*STABLE_RATIO_TABLE, strict=True)
    return float(np.interp(zeta, z, r))


def max_stable_dt_s(lat: Lattice, k_mu: tuple[float, float] | None = None) -> float:
    """Largest timestep, s, ``BulletBackend`` accepts for ``lat`` (``k_mu`` as for
    :func:`damping_ratio`)."""
    k = (k_mu or (lat.spring_stiffness_n_per_m,))[0]
    omega = math.sqrt(k / lat.particle_mass_kg)
    return max_stable_ratio(damping_ratio(lat, k_mu)) / omega

MODEL_REVISION = 3
"""Bumped whenever a code change moves this backend's results (2: the shared force filter
and lift velocity of envs/physics/base.py; 3: the palm stop, the rotation-free blow-up
check), so cached labels are not reused across it."""
