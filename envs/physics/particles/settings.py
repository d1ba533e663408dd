"""The particle system's numerical settings, and what they give for one lattice: the
contact stiffness and the time step.

Symplectic Euler on a damped oscillator x'' = -omega^2 x - gamma x' is stable while
``r^2 = (omega dt)^2 + 2 gamma dt < 4`` (its Jury criterion). For the whole system omega^2
is bounded by ``lambda_s + (k_c + k_t)/m`` (lambda_s: the largest eigenvalue of the lattice
stiffness matrix over m, computed at reset; a particle touching a palm and the ground at
once feels k_c along one axis and k_t along another) and gamma by the springs' damping
``lambda_s mu / k`` (their damping matrix is mu/k times their stiffness matrix) plus the
contact dampers ``(c_n + c_t)/m``. The bound trusted is r = ``MEASURED_STABLE_RATIO``, a
little below the theory's 2 (docs/measurements.md, 'Particle stability').

* Contact stiffness, paper mode: k_c is chosen so that at dt_ref = T0/10 = 0.1 sqrt(m/k)
  (the largest step allowed: docs/measurements.md, 'Design notes') r equals
  ``ParticleSettings.stability_ratio``, ignoring the springs' own damping. Stiff enough
  that the penalty springs in series cost only a few percent of the rigid-plate D, soft
  enough that contact never sets the step of an undamped object. Material and target
  modes: a physical setting, ``contact_layer_m`` of the material under each contact; the
  default step is then the smaller of T0/10 and the bound it leaves.
* Refused: ``dt_s`` above ``min(T0/10, the dt at which r = MEASURED_STABLE_RATIO)``.
  Default: ``min(T0/10, the dt at which r = stability_ratio)``, i.e. T0/10 unless the
  object's own damping is strong.
* ``step_rule="stability"`` drops the paper's T0/10: the step is the integrator's own bound
  at r = ``step_ratio`` (default ``stability_ratio``), at most ``max_step_s``, and never
  shorter than the "t0_over_10" rule's; refused above r = ``MEASURED_STABLE_RATIO``. In the
  paper mode the contact is chosen to reach r = 1.8 at T0/10, so the two rules nearly agree;
  in the material modes, whose contact is physical, T0/10 sits at r = 0.5-1.1 and the
  integrator's bound is 2-5x longer (docs/fast_schedule.md). ``dt_fraction`` scales whichever
  default the rule gives: the accuracy budget's reference runs at a quarter of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg as spla

from softgrasp.envs.model.lattice import Lattice
from softgrasp.envs.model.stiffness import assemble_stiffness, ground_sag_m, plate_contact_sets
from softgrasp.envs.physics.base import SHARED_SETTING_BOUNDS, DivergenceLimits
from softgrasp.envs.util.validation import Bounds, check_choice, check_range, validate_fields

# Largest r = sqrt((omega dt)^2 + 2 gamma dt) trusted: every run of the stability sweep
# with r <= 1.96 was stable (docs/measurements.md, 'Particle stability').
MEASURED_STABLE_RATIO = 1.95
# Matrices up to this many DOFs get a dense eigen-solve (ARPACK needs more than a few DOFs).
_DENSE_EIG_MAX_DOF = 600
# Relative tolerance of the sparse eigen-solve for lambda_s (it only sets a bound).
_EIG_TOL = 1e-6
STEP_RULES = ("t0_over_10", "stability")


@dataclass(frozen=True)
class ParticleSettings:
    """Numerical and rig settings of :class:`ParticleBackend` (SI units)."""

    stability_ratio: float = 1.8
    """Target r (module docstring) at dt = T0/10; sets the paper mode's contact stiffness
    (and bounds the default step in every mode)."""
    contact_layer_m: float = 0.001
    """Material and target modes: each contact particle's normal stiffness is that of a
    layer of the object's material this thick under its alpha^2 of palm, E alpha^2 / layer
    (a contact stiffness per area of E / layer, whatever the spacing), m."""
    tangential_stiffness_fraction: float = 0.25
    """Stick-spring stiffness k_t as a fraction of the normal penalty stiffness k_c."""
    contact_damping_ratio: float = 0.1
    """Damping ratio of one particle on its contact springs (c = 2 zeta sqrt(k m))."""
    palm_mass_ratio: float = 1.0
    """Virtual palm mass in force mode, as a multiple of the object's mass."""
    palm_damping_ratio: float = 1.0
    """Damping ratio of the force-mode palm on the estimated object stiffness."""
    force_filter_tau_s: float = 0.002
    """Time constant of the first-order filter on sensed forces, s (0: raw)."""
    settle_s: float = 0.02
    """Simulated time reset() lets the object settle on the ground, s."""
    dynamic_settle_s: float = 0.3
    """Settling time at reset when the static sag cannot be solved (one resting particle)."""
    settle_speed_m_s: float = 0.0
    """Above 0: the settle ends early, after a whole ``settle_s``, once every particle is
    slower than this (the fast schedule); 0: the settle lasts its full time."""
    open_clearance_fraction: float = 0.25
    """reset() opens each palm this fraction of the object's x extent clear of it."""
    max_node_speed_m_s: float = 20.0
    """A particle (or palm) faster than this counts as a blow-up, m/s. Above PyBullet's
    5 m/s: the settling transient of coarse, light lattices passes 5 m/s for a moment,
    while a real blow-up grows exponentially past 20 m/s within a few more steps
    (docs/measurements.md, 'Particle divergence threshold')."""
    max_bbox_growth: float = 1.5
    """A bounding-box extent above this multiple of the largest starting extent diverges."""
    max_palm_travel_factor: float = 4.0
    """A palm beyond (this x the object's largest extent + the open gap) from x=0 diverges."""
    ground_friction: float | None = None
    """Coulomb coefficient of the ground; None uses the spec's palm friction."""
    step_rule: str = "t0_over_10"
    """How the default step is bounded: "t0_over_10" (the paper's T0/10 and the stability
    bound, the smaller) or "stability" (the stability bound at ``stability_ratio`` alone)."""
    step_ratio: float | None = None
    """The "stability" rule's r (None: ``stability_ratio``); where its step is shorter than
    the "t0_over_10" rule's, that one is taken."""
    max_step_s: float | None = None
    """The "stability" rule's step is at most this, s (None: no cap), unless the "t0_over_10"
    rule's is longer (the fast schedule's probes: enough samples for the damping fit)."""
    dt_fraction: float = 1.0
    """The default step times this (1: the rule's step; a convergence study's reference: 1/4)."""

    def __post_init__(self) -> None:
        validate_fields(self, {**SHARED_SETTING_BOUNDS, **_SETTINGS_BOUNDS})
        check_choice("ParticleSettings.step_rule", self.step_rule, STEP_RULES)
        if self.step_ratio is not None:
            check_range("ParticleSettings.step_ratio", self.step_ratio, _SETTINGS_BOUNDS[
                "stability_ratio"])
        if self.max_step_s is not None:
            check_range("ParticleSettings.max_step_s", self.max_step_s, Bounds(1e-7, 0.01))
        if self.ground_friction is not None:
            check_range("ParticleSettings.ground_friction", self.ground_friction,
                        Bounds(0.0, 2.0))

    @property
    def divergence(self) -> DivergenceLimits:
        return DivergenceLimits(self.max_node_speed_m_s, self.max_bbox_growth)


_SETTINGS_BOUNDS = {
    "stability_ratio": Bounds(0.0, MEASURED_STABLE_RATIO, low_inclusive=False),
    "contact_layer_m": Bounds(1e-5, 0.1),
    "tangential_stiffness_fraction": Bounds(0.0, 10.0, low_inclusive=False),
    "contact_damping_ratio": Bounds(0.0, 1.0),
    "palm_mass_ratio": Bounds(0.0, 1e3, low_inclusive=False),
    "palm_damping_ratio": Bounds(0.0, 10.0, low_inclusive=False),
    "dynamic_settle_s": Bounds(0.0, 10.0),
    "settle_speed_m_s": Bounds(0.0, 1.0),
    "open_clearance_fraction": Bounds(0.0, 10.0, low_inclusive=False),
    "max_palm_travel_factor": Bounds(1.0, 1e3, low_inclusive=False),
    "dt_fraction": Bounds(1e-3, 1.0, low_inclusive=False),
}


@dataclass(frozen=True)
class Derived:
    """The constants of one lattice under one ``ParticleSettings``."""

    lambda_s: float  # largest eigenvalue of the spring stiffness matrix / m, 1/s^2
    kc: float
    kt: float
    cn: float
    ct: float
    omega2: float
    gamma: float
    dt_ref: float
    n_face: int
    sag: np.ndarray | None

    def step_bound(self, ratio: float) -> float:
        """Largest dt with omega^2 dt^2 + 2 gamma dt <= ratio^2 (damped symplectic Euler)."""
        return step_bound(self.omega2, self.gamma, ratio)

    def max_dt_for(self, settings: ParticleSettings) -> float:
        """The largest step ``settings.step_rule`` accepts: the measured stable bound, and
        under "t0_over_10" at most T0/10."""
        bound = self.step_bound(MEASURED_STABLE_RATIO)
        return bound if settings.step_rule == "stability" else min(self.dt_ref, bound)

    def default_dt_for(self, settings: ParticleSettings) -> float:
        """The step run when none is requested, under ``settings``' rule and fraction."""
        paper = min(self.dt_ref, self.step_bound(settings.stability_ratio))
        if settings.step_rule == "stability":
            ratio = settings.step_ratio or settings.stability_ratio
            cap = settings.max_step_s if settings.max_step_s is not None else math.inf
            paper = max(paper, min(self.step_bound(ratio), cap))
        return settings.dt_fraction * paper

    def bound_detail(self, settings: ParticleSettings) -> str:
        """What :meth:`max_dt_for` is, in words (for the refusal of a longer step)."""
        bound = f"the contact bound {self.step_bound(MEASURED_STABLE_RATIO):g} s of this lattice"
        if settings.step_rule == "stability":
            return bound
        return f"min of T0/10 = {self.dt_ref:g} s and {bound}"


def largest_stiffness_eigenvalue(lattice: Lattice, masses_kg: np.ndarray | None = None
                                 ) -> float:
    """The stiffness matrix's largest eigenvalue, N/m; with ``masses_kg`` (N,), that of
    M^-1/2 K M^-1/2 instead, 1/s^2 (omega_max^2 of unequal particles)."""
    k = assemble_stiffness(lattice)
    if masses_kg is not None:
        scale = scipy.sparse.diags(np.repeat(1.0 / np.sqrt(masses_kg), 3))
        k = (scale @ k @ scale).tocsr()
    if k.shape[0] <= _DENSE_EIG_MAX_DOF:
        return float(scipy.linalg.eigvalsh(k.toarray())[-1])
    return float(spla.eigsh(k, k=1, which="LA", tol=_EIG_TOL, return_eigenvectors=False)[0])


def step_bound(omega2: float, gamma: float, ratio: float) -> float:
    """Largest dt with omega^2 dt^2 + 2 gamma dt <= ratio^2 (damped symplectic Euler)."""
    return (-gamma + math.sqrt(gamma * gamma + ratio * ratio * omega2)) / omega2


def derive(lattice: Lattice, settings: ParticleSettings, gravity: float) -> Derived:
    """Contact stiffness and damping, the stability bound's omega^2 and gamma, the static
    sag under ``gravity`` (None without a solvable one) of ``lattice``."""
    # Unequal particles (regions of their own density): contacts and the step answer to
    # the lightest, the springs' omega_max to the mass-weighted eigenproblem.
    m = lattice.lightest_particle_kg
    k = lattice.spring_stiffness_n_per_m
    if lattice.particle_masses_kg is None:
        lambda_s = largest_stiffness_eigenvalue(lattice) / m
    else:
        lambda_s = largest_stiffness_eigenvalue(lattice, lattice.particle_masses_kg)
    dt_ref = lattice.max_stable_dt_s()
    r = settings.stability_ratio
    frac = settings.tangential_stiffness_fraction
    zeta = settings.contact_damping_ratio
    # k_c = m q^2 with q solving (dt omega)^2 + 2 gamma dt = r^2 at dt_ref, where
    # omega^2 = lambda_s + (1 + frac) q^2 and the contact part of gamma is
    # 2 zeta (1 + sqrt(frac)) q. The springs' own damping is left out here: it lowers the
    # step of a strongly damped object rather than its contact stiffness.
    if lattice.modulus_pa is not None:
        # A material's contact is a physical stiffness: a layer of it under each particle's
        # share (alpha^2) of the palm. The step is then bounded by it, not the reverse.
        kc = lattice.modulus_pa * lattice.alpha_m**2 / settings.contact_layer_m
    else:
        qa = dt_ref**2 * (1.0 + frac)
        qb = 4.0 * dt_ref * zeta * (1.0 + math.sqrt(frac))
        qc = dt_ref**2 * lambda_s - r * r
        if qc >= 0.0:
            raise ValueError(
                f"stability_ratio={r:g} leaves no room for contact: the lattice alone has"
                f" dt*omega = {dt_ref * math.sqrt(lambda_s):.3g} at T0/10; raise"
                " stability_ratio"
            )
        q = (-qb + math.sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa)
        kc = m * q * q
    kt = frac * kc
    cn = 2.0 * zeta * math.sqrt(kc * m)
    ct = 2.0 * zeta * math.sqrt(kt * m)
    omega2 = lambda_s + (kc + kt) / m
    # The springs' damping matrix is (mu / k) times their stiffness matrix (same geometry).
    if lattice.spec.regions:  # regions' own retardation times: the longest bounds the step
        tau = float(np.max(lattice.spring_mu_n_s_per_m / lattice.spring_k_n_per_m))
        gamma = lambda_s * tau + (cn + ct) / m
    else:  # in this order, not lambda_s * (mu / k): the paper mode's step, bit for bit
        gamma = lambda_s * lattice.spring_damping_n_s_per_m / k + (cn + ct) / m
    minus, plus = plate_contact_sets(lattice)
    sag = ground_sag_m(lattice, gravity, kc, kt) if gravity > 0.0 else None
    return Derived(
        lambda_s, kc, kt, cn, ct, omega2, gamma, dt_ref, int(min(len(minus), len(plus))), sag
    )


def same_lattice(a: Lattice, b: Lattice) -> bool:
    """Whether ``a`` and ``b`` hold the same lattice (so the derived constants carry over)."""
    return a is b or (
        a.spec == b.spec
        and a.points.shape == b.points.shape
        and a.springs.shape == b.springs.shape
        and a.spring_damping_n_s_per_m == b.spring_damping_n_s_per_m
        and a.spring_stiffness_n_per_m == b.spring_stiffness_n_per_m
        and a.particle_mass_kg == b.particle_mass_kg
        and np.array_equal(a.masses_kg, b.masses_kg)
        and np.array_equal(a.points, b.points)
        and np.array_equal(a.spring_k_n_per_m, b.spring_k_n_per_m)
        and np.array_equal(a.spring_mu_n_s_per_m, b.spring_mu_n_s_per_m)
        and np.array_equal(a.springs, b.springs)
    )
