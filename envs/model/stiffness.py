"""Ground-truth static stiffness of a lattice: the exact linear statics of its spring network.

The paper's deformability D (section IV, Fig. 5) is the slope of f = D x: palm force over the
reduction of the palm gap. For the particle backend it can be computed exactly, without any
time stepping, from the spring network linearized about its rest state.

**Definition** (:func:`static_stiffness_n_per_m` with the defaults; the probe,
``softgrasp.envs.rig.probes.measure_deformability``, estimates the same quantity): D is the
small-strain
stiffness, in N/m, of the lattice alone squeezed between two rigid, flat plates normal to x,
infinite in y and z, that grip without slip the particles they meet first, the lattice in its
rest pose, with no ground, no gravity and no preload. Precisely:

* the structure is every Kelvin spring of the lattice linearized at rest: spring s between
  particles i and j with unit direction n contributes ``k n n^T`` to the 3x3 blocks
  (i, i), (j, j) and ``-k n n^T`` to (i, j), (j, i); damping plays no part in statics;
* the **contact sets** are the particles a flat plate normal to x meets first: those of
  ``faces_minus_x`` (``faces_plus_x``) whose x lies within ``_FLAT_TOL`` alpha of the lowest
  (highest) x of the lattice. For a box these are exactly the two x faces; for a lattice
  whose extreme x layer is one particle (the pole of a sphere, a capsule or a pointy mesh)
  it is that particle alone, and it stays so until the plates have travelled about alpha:
  D is then the stiffness of the lattice's tips, which is what the palms feel;
* the two rigid plates close symmetrically: every particle of the -x set moves by +delta/2
  in x, every particle of the +x set by -delta/2, and both sets are **held by stick
  friction**: their y and z displacements are zero (all three DOFs of a contact particle
  are fixed, the rest are free). This is the backend's contact model below its Coulomb
  limit (a tangential anchor spring, see ``particles.py``), so a squeeze that does not
  slip reproduces it;
* D = (force the -x plate exerts along x) / delta, in N/m. By symmetry the +x plate carries
  the same force. A rotation of the held lattice about x leaves D unchanged (the plates map
  onto themselves); where the held particles all lie on one line along x (one particle per
  plate) that rotation is a zero-energy mode, pinned here by a spring on one DOF it moves:
  the spring carries no force (a solution with that DOF at rest exists), D is unchanged.

"Small-strain": the springs are linear in the displacement, so D is the tangent at zero
compression. The real network softens as it is compressed (its diagonal springs turn):
:func:`secant_stiffness_n_per_m` solves the same plates with the full nonlinear springs;
at 1 mm of compression the secant is 1-2.5% below D for the lattices of the object
families (the tangent twice that), which is why the probe keeps its compressions small.

Passing ``normal_contact_stiffness_n_per_m`` (and the tangential one) replaces the rigid
constraints by the backend's penalty springs between each contact particle and its plate:
that is the stiffness a simulated squeeze measures on the palm gap, 2-3% below the
rigid-plate D because the penalty springs sit in series with the object (the probe reads
the object's own compression instead, between its x faces).

Gravity and the ground play no part in D; :func:`ground_sag_m` is the same linear statics
for an object resting on the ground under gravity (the settled state the backend starts
from). On the ground the bottom layer is held by the ground's stick friction, which makes
a squeeze read stiffer than D (up to +50% for heavy boxes): the probe lifts the object.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from softgrasp.envs.model.generic.spring_laws import stiffened

if TYPE_CHECKING:  # a type only: the lattice imports this module (lattice_rigidity)
    from softgrasp.envs.model.lattice import Lattice

# A particle counts as on a flat face when its coordinate lies within this fraction of
# alpha of the extreme one: it absorbs rounding of the lattice coordinates only.
_FLAT_TOL = 1e-6
# A static sag larger than this fraction of alpha is a spurious near-null-mode solution.
_MAX_SAG_FRACTION = 0.25


def assemble_stiffness(lattice: Lattice) -> sp.csr_matrix:
    """The (3N, 3N) stiffness matrix of the spring network at rest, N/m (DOF 3 i + axis)."""
    i, j = lattice.springs[:, 0], lattice.springs[:, 1]
    d = lattice.points[j] - lattice.points[i]
    n = d / np.linalg.norm(d, axis=1, keepdims=True)
    blocks = _spring_k(lattice)[:, None, None] * n[:, :, None] * n[:, None, :]  # (S, 3, 3)
    return _assemble(i, j, blocks, lattice.num_particles)


def _spring_k(lattice: Lattice) -> np.ndarray:
    """(S,) k of each spring; a network given with one k (``spring_stiffness_n_per_m``
    only, as the rigidity test builds) has it on every spring."""
    k = getattr(lattice, "spring_k_n_per_m", None)
    return np.full(len(lattice.springs), float(lattice.spring_stiffness_n_per_m)) if k is None \
        else k


def _assemble(i: np.ndarray, j: np.ndarray, blocks: np.ndarray, n_particles: int) -> sp.csr_matrix:
    """The (3N, 3N) matrix of springs (i, j) with (S, 3, 3) blocks: +B on the ii and jj
    blocks, -B on ij and ji."""
    ax = np.arange(3)
    rows, cols, vals = [], [], []
    for a, b, sign in ((i, i, 1.0), (j, j, 1.0), (i, j, -1.0), (j, i, -1.0)):
        rows.append((3 * a[:, None, None] + ax[None, :, None]).repeat(3, axis=2).ravel())
        cols.append((3 * b[:, None, None] + ax[None, None, :]).repeat(3, axis=1).ravel())
        vals.append(sign * blocks.ravel())
    size = 3 * n_particles
    return sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(size, size)
    ).tocsr()


def plate_contact_sets(lattice: Lattice) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the particles the -x and +x plates meet first (see the module docstring)."""
    x = lattice.points[:, 0]
    tol = _FLAT_TOL * lattice.alpha_m
    minus = np.flatnonzero(lattice.faces_minus_x & (x <= x.min() + tol))
    plus = np.flatnonzero(lattice.faces_plus_x & (x >= x.max() - tol))
    return minus, plus


def bottom_contact_set(lattice: Lattice) -> np.ndarray:
    """Indices of the particles in the lowest z layer: the ones resting on the ground."""
    z = lattice.points[:, 2]
    return np.flatnonzero(z <= z.min() + _FLAT_TOL * lattice.alpha_m)


def _penalty_matrix(
    n_dof: int, nodes: np.ndarray, normal_axis: int, k_normal: float, k_tangential: float
) -> sp.csr_matrix:
    diag = np.zeros(n_dof)
    for axis in range(3):
        diag[3 * nodes + axis] = k_normal if axis == normal_axis else k_tangential
    return sp.diags(diag).tocsr()


def _check_positive(name: str, value: float | None) -> None:
    if value is not None and not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name}={value!r} must be a positive finite stiffness in N/m or None")


def _held(lattice: Lattice) -> tuple[np.ndarray, np.ndarray, np.ndarray, sp.csr_matrix]:
    """The contact sets, the (3N,) fixed-DOF mask of the gripped plates and the pin (a
    diagonal of one spring on one DOF, else zero) of the zero-energy rotation about x that
    a held set lying on one line along x leaves free (see the module docstring)."""
    minus, plus = plate_contact_sets(lattice)
    held, n_dof = np.concatenate([minus, plus]), 3 * lattice.num_particles
    fixed = np.zeros(n_dof, dtype=bool)
    for axis in range(3):
        fixed[3 * held + axis] = True
    pin = np.zeros(n_dof)
    yz = lattice.points[held, 1:]
    if np.ptp(yz, axis=0).max() <= _FLAT_TOL * lattice.alpha_m:
        arm = lattice.points[:, 1:] - yz[0]  # the rotation moves p along (-arm_z, arm_y)
        p = int(np.argmax(np.hypot(arm[:, 0], arm[:, 1])))
        if not fixed[3 * p]:
            axis = 1 if abs(arm[p, 1]) >= abs(arm[p, 0]) else 2
            pin[3 * p + axis] = lattice.spring_stiffness_n_per_m
    return minus, plus, fixed, sp.diags(pin).tocsr()


def _unit_squeeze(lattice: Lattice, k: sp.csr_matrix) -> np.ndarray:
    """(3N,) linear displacement of the rigid gripping plates closed by a unit gap."""
    minus, plus, fixed, pin = _held(lattice)
    u = np.zeros(k.shape[0])
    u[3 * minus], u[3 * plus] = 0.5, -0.5  # each plate moves inward by 1/2
    free = ~fixed
    if free.any():
        rhs = -(k[free][:, fixed] @ u[fixed])
        u[free] = _solve((k + pin)[free][:, free], rhs)
    return u


def static_stiffness_n_per_m(
    lattice: Lattice,
    normal_contact_stiffness_n_per_m: float | None = None,
    tangential_contact_stiffness_n_per_m: float | None = None,
) -> float:
    """D = plate force / plate gap reduction (N/m) of ``lattice`` squeezed between x plates.

    With both contact stiffnesses ``None`` (the default) the plates are rigid and the
    contact particles stick: the ground-truth D (the module docstring defines it). With
    values, each contact particle is tied to its plate by a penalty spring of that
    stiffness along x (normal) and along y and z (tangential, the stick spring): the
    stiffness the particle backend's squeeze measures on the palm gap.
    """
    _check_positive("normal_contact_stiffness_n_per_m", normal_contact_stiffness_n_per_m)
    _check_positive("tangential_contact_stiffness_n_per_m", tangential_contact_stiffness_n_per_m)
    if (normal_contact_stiffness_n_per_m is None) != (tangential_contact_stiffness_n_per_m is None):
        raise ValueError(
            "give both normal_contact_stiffness_n_per_m and tangential_contact_stiffness_n_per_m"
            " (penalty plates) or neither (rigid plates)"
        )
    k = assemble_stiffness(lattice)
    minus, plus, _, pin = _held(lattice)
    if normal_contact_stiffness_n_per_m is None:
        return float((k @ _unit_squeeze(lattice, k))[3 * minus].sum())
    plate = np.zeros(k.shape[0])
    plate[3 * minus], plate[3 * plus] = 0.5, -0.5
    kp = _penalty_matrix(
        k.shape[0], np.concatenate([minus, plus]), 0, normal_contact_stiffness_n_per_m,
        tangential_contact_stiffness_n_per_m,
    )
    u = _solve(k + kp + pin, kp @ plate)
    return float(normal_contact_stiffness_n_per_m * (0.5 - u[3 * minus]).sum())


def _spring_forces(lattice: Lattice, pos: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
    """(3N,) force of the nonlinear springs on every particle at ``pos`` (N, 3), and their
    tangent stiffness matrix there (``k n n^T + t / L (I - n n^T)`` per spring, t its tension)."""
    i, j = lattice.springs[:, 0], lattice.springs[:, 1]
    d = pos[j] - pos[i]
    length = np.linalg.norm(d, axis=1)
    n = d / length[:, None]
    k = _spring_k(lattice)
    tension, k = stiffened(lattice, length, k * (length - lattice.rest_lengths), k)
    force = np.zeros_like(pos)
    np.add.at(force, i, tension[:, None] * n)
    np.add.at(force, j, -tension[:, None] * n)
    nn = n[:, :, None] * n[:, None, :]
    blocks = k[:, None, None] * nn + (tension / length)[:, None, None] * (np.eye(3) - nn)
    return force.ravel(), _assemble(i, j, blocks, lattice.num_particles)


def secant_stiffness_n_per_m(lattice: Lattice, delta_m: float, max_iterations: int = 40) -> float:
    """Plate force / ``delta_m`` of the same rigid gripping plates closed by ``delta_m``, with
    the full nonlinear springs (Newton from the linear solution): D's secant at a finite
    compression, D itself as ``delta_m`` goes to 0. Raises ``ValueError`` without convergence."""
    check = float(delta_m)
    if not (np.isfinite(check) and 0 < check < lattice.alpha_m):
        raise ValueError(f"delta_m={delta_m!r} must lie in (0, alpha_m={lattice.alpha_m:g})")
    minus, _, fixed, pin = _held(lattice)
    u = check * _unit_squeeze(lattice, assemble_stiffness(lattice))
    free = ~fixed
    tol = _FLAT_TOL * lattice.spring_stiffness_n_per_m * check
    for _ in range(max_iterations):
        force, tangent = _spring_forces(lattice, lattice.points + u.reshape(-1, 3))
        if not free.any() or np.abs(force[free]).max() <= tol:
            return float(-force[3 * minus].sum() / check)
        u[free] += _solve((tangent + pin)[free][:, free], force[free])
    raise ValueError(f"the nonlinear squeeze by delta_m={check:g} did not converge")


def _solve(matrix: sp.spmatrix, rhs: np.ndarray) -> np.ndarray:
    """Sparse direct solve that refuses a mechanism (a singular network) with a sentence."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", spla.MatrixRankWarning)
        try:
            u = spla.spsolve(sp.csc_matrix(matrix), rhs)
        except (spla.MatrixRankWarning, RuntimeError) as exc:
            raise ValueError(
                "the spring network between the plates is a mechanism (singular stiffness):"
                " some particles can move without stretching a spring; add spring sets"
                f" (shear, body_diagonal) to the lattice ({exc})"
            ) from exc
    if not np.all(np.isfinite(u)):
        raise ValueError("the spring network between the plates is singular: no static D")
    return np.atleast_1d(u)


def ground_sag_m(
    lattice: Lattice,
    gravity_m_s2: float,
    normal_contact_stiffness_n_per_m: float,
    tangential_contact_stiffness_n_per_m: float,
) -> np.ndarray | None:
    """(N, 3) static displacement of the object resting on the ground under gravity, m.

    The lowest layer is tied to the ground by the backend's penalty springs (normal along z,
    stick along x and y). Returns ``None`` where that support leaves the network singular
    (a shape that rests on one particle): the caller then settles it dynamically.
    """
    bottom = bottom_contact_set(lattice)
    k = assemble_stiffness(lattice)
    n_dof = k.shape[0]
    kp = _penalty_matrix(
        n_dof, bottom, 2, normal_contact_stiffness_n_per_m, tangential_contact_stiffness_n_per_m
    )
    load = np.zeros(n_dof)
    load[2::3] = -lattice.masses_kg * gravity_m_s2
    system = (k + kp).tocsc()
    try:
        u = _solve(system, load)
    except ValueError:
        return None
    residual = np.linalg.norm(system @ u - load)
    if residual > _FLAT_TOL * max(np.linalg.norm(load), np.finfo(float).tiny):
        return None
    # On one bottom particle the network can turn about it: the solve may then "succeed"
    # with a huge rotation along that near-null mode (seen: capsules blown up at reset).
    # A real sag is a small fraction of the spacing.
    if np.max(np.abs(u)) > _MAX_SAG_FRACTION * lattice.alpha_m:
        return None
    return u.reshape(-1, 3)


def spring_energy_j(lattice: Lattice, points_m: np.ndarray) -> np.ndarray:
    """(B,) elastic energy of the springs for positions (B, N, 3) in the lattice's order."""
    i, j = lattice.springs[:, 0], lattice.springs[:, 1]
    stretch = np.linalg.norm(points_m[:, i] - points_m[:, j], axis=2) - lattice.rest_lengths
    if lattice.uniform_springs:  # the paper's one k, summed as it always was
        return 0.5 * lattice.spring_stiffness_n_per_m * np.sum(stretch * stretch, axis=1)
    return 0.5 * np.sum(lattice.spring_k_n_per_m * stretch * stretch, axis=1)
