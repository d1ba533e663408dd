"""Which lattice particles the spring network holds rigidly (springs as 1D bars).

A spring network is rigid when its stiffness matrix has no zero-energy mode but the 6
rigid-body ones. A particle whose spring directions do not span 3D moves along their normal
without stretching any (a cone's tip, a fin one particle thick); a cluster joined to the rest
through one particle or one line of particles turns about it (a hinge). Either makes the
exact static solve singular. :func:`held_particles` decides which particles to keep:

1. it drops, again and again, every particle whose spring directions do not span 3D
   (:data:`UNDER_HELD`): dropping one can leave a neighbour under-held;
2. it certifies the rest by growing a rigid body from a triangle of springs: a particle joins
   when three of its springs to the body have independent directions (a Henneberg step, which
   keeps a framework infinitesimally rigid). The test is exact: directions are the integer
   lattice offsets. Every lattice of the shipped families is certified by this step alone;
3. only if growth does not reach every particle it counts the zero-energy modes of the
   stiffness matrix (the largest grown body collapsed to its 6 rigid motions, so the
   eigen-solve is small): 6 means rigid after all (keep all that step 1 kept); more is a
   mechanism, and it keeps the largest grown body and drops the rest (:data:`HINGED`).

Dropping, not adding springs: a particle the Kelvin network cannot hold sits on a feature
thinner than one lattice spacing, which the lattice does not resolve anyway; extra springs
would reach past lattice neighbours with lengths and stiffnesses the paper's network does not
have (and that the tetrahedral export cannot carry). The object's mass stays the spec's: it is
shared by the particles kept.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

UNDER_HELD = "under-held"
"""Reason: the particle's springs do not point in three independent directions."""
HINGED = "hinged"
"""Reason: the particle is off the largest rigid body (joined through a hinge or a line)."""
REASONS = (UNDER_HELD, HINGED)

RIGID_BODY_MODES = 6
# Eigenvalues of the stiffness matrix (unit spring stiffness) below this are zero-energy
# modes: rounding leaves ~1e-15, while the softest real mode measured (a 21x21x3 plate
# bending, 1323 particles) is 2e-3.
ZERO_MODE_TOL = 1e-9
# Up to this many degrees of freedom a dense eigen-solve is faster than a sparse one.
_DENSE_DOF = 900
# Shift of the sparse shift-invert eigen-solve, in units of the spring stiffness: makes the
# positive semi-definite matrix definite for the factorization, far below any real mode.
_SHIFT = -1e-3
# det of sum d d^T over integer offsets is an integer: > 0.5 means > 0 exactly.
_DET_HALF = 0.5


class Held(NamedTuple):
    """The outcome of :func:`held_particles`."""

    keep: np.ndarray
    """(N,) bool: the particle is held rigidly."""
    reason: np.ndarray
    """(N,) index into :data:`REASONS` of why a particle is dropped; -1 where kept."""


def _span_det(n: int, owner: np.ndarray, off: np.ndarray) -> np.ndarray:
    """Per particle, det of the sum of d d^T over the offsets ``off`` owned by it."""
    xx, yy, zz, xy, xz, yz = (
        np.bincount(owner, weights=off[:, a] * off[:, b], minlength=n)
        for a, b in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
    )
    return xx * (yy * zz - yz * yz) - xy * (xy * zz - yz * xz) + xz * (xy * yz - yy * xz)


def _under_held(n: int, springs: np.ndarray, off: np.ndarray) -> np.ndarray:
    """(N,) bool: alive after dropping, until none is left, particles that do not span 3D."""
    alive = np.ones(n, dtype=bool)
    while True:
        s = alive[springs[:, 0]] & alive[springs[:, 1]]
        owner = np.concatenate([springs[s, 0], springs[s, 1]])
        d = np.concatenate([off[s], off[s]])
        weak = alive & (_span_det(n, owner, d) < _DET_HALF)
        if not weak.any():
            return alive
        alive &= ~weak


def _grow(n: int, springs: np.ndarray, off: np.ndarray, seed: list[int]) -> np.ndarray:
    """(N,) bool: the rigid body grown from ``seed`` by Henneberg steps."""
    body = np.zeros(n, dtype=bool)
    body[seed] = True
    while True:
        in0, in1 = body[springs[:, 0]], body[springs[:, 1]]
        one = in0 ^ in1
        outside = np.where(in0[one], springs[one, 1], springs[one, 0])
        new = _span_det(n, outside, off[one]) >= _DET_HALF
        new &= ~body
        if not new.any():
            return body
        body |= new


def _triangle(p: int, adjacency: sp.csr_matrix, off_of, alive: np.ndarray) -> list[int] | None:
    """Three alive particles joined pairwise by springs, not collinear, one of them ``p``."""
    nbr = [q for q in adjacency.indices[adjacency.indptr[p]:adjacency.indptr[p + 1]] if alive[q]]
    for a_pos, a in enumerate(nbr):
        for b in nbr[a_pos + 1:]:
            if adjacency[a, b] and np.any(np.cross(off_of(p, a), off_of(p, b))):
                return [p, int(a), int(b)]
    return None


def zero_energy_modes(points: np.ndarray, springs: np.ndarray,
                      rigid: np.ndarray | None = None) -> int:
    """Zero-energy modes of the network (6 when rigid; a count of 7 means 7 or more).

    ``rigid``, a (N,) mask of particles known to form a rigid body (at least 3, not on a
    line), shrinks the problem: that body moves by its 6 rigid DOFs only. With an
    orthonormal basis of them the compressed matrix's eigenvalues interlace the full one's,
    so the count and the threshold stay the same.
    """
    from softgrasp.envs.model.stiffness import assemble_stiffness  # it imports this package

    n = len(points)
    net = SimpleNamespace(points=points, springs=springs, spring_stiffness_n_per_m=1.0,
                          num_particles=n)
    k = assemble_stiffness(net)
    if rigid is not None and rigid.sum() >= 3:
        k = _compress(k, points, rigid)
    want = RIGID_BODY_MODES + 1
    if k.shape[0] <= max(_DENSE_DOF, want + 1):
        ev = np.linalg.eigvalsh(k.toarray())
    else:
        ev = spla.eigsh(k.tocsc(), k=want, sigma=_SHIFT, which="LM",
                        return_eigenvectors=False)
    return int(np.sum(ev < ZERO_MODE_TOL))


def _compress(k: sp.csr_matrix, points: np.ndarray, rigid: np.ndarray) -> sp.csr_matrix:
    """T^T K T with T's columns: an orthonormal basis of the body's rigid motions, then the
    other particles' own DOFs."""
    body, rest = np.flatnonzero(rigid), np.flatnonzero(~rigid)
    x = points[body] - points[body].mean(axis=0)
    motions = np.zeros((len(body), 3, 6))
    motions[:, [0, 1, 2], [0, 1, 2]] = 1.0
    for axis in range(3):
        motions[:, :, 3 + axis] = np.cross(np.eye(3)[axis], x)
    q = np.linalg.qr(motions.reshape(-1, 6))[0]
    rows_b = (3 * body[:, None] + np.arange(3)).ravel()
    rows_r = (3 * rest[:, None] + np.arange(3)).ravel()
    t_body = sp.coo_matrix((q.ravel(), (np.repeat(rows_b, 6), np.tile(np.arange(6), len(rows_b)))),
                           shape=(k.shape[0], 6 + len(rows_r)))
    t_rest = sp.coo_matrix((np.ones(len(rows_r)), (rows_r, 6 + np.arange(len(rows_r)))),
                           shape=t_body.shape)
    t = (t_body + t_rest).tocsr()
    return (t.T @ k @ t).tocsr()


def held_particles(grid_index: np.ndarray, springs: np.ndarray, points: np.ndarray) -> Held:
    """Which particles of a connected lattice the springs hold (see the module docstring)."""
    n = len(grid_index)
    grid = np.asarray(grid_index, dtype=np.int64)
    off = (grid[springs[:, 1]] - grid[springs[:, 0]]).astype(float)
    reason = np.full(n, -1, dtype=np.int8)
    alive = _under_held(n, springs, off)
    reason[~alive] = REASONS.index(UNDER_HELD)
    s = springs[alive[springs[:, 0]] & alive[springs[:, 1]]]
    s_off = (grid[s[:, 1]] - grid[s[:, 0]]).astype(float)
    adjacency = sp.coo_matrix((np.ones(len(s)), (s[:, 0], s[:, 1])), shape=(n, n))
    adjacency = (adjacency + adjacency.T).tocsr()
    off_of = lambda a, b: grid[b] - grid[a]  # noqa: E731 - a local lookup
    # Seed in the middle: growth then needs about a radius of rounds, not a diameter.
    order = np.argsort(np.linalg.norm(points - points[alive].mean(axis=0), axis=1)
                       if alive.any() else np.zeros(n), kind="stable")
    bodies: list[np.ndarray] = []
    covered = ~alive
    for p in order:
        if covered[p]:
            continue
        seed = _triangle(int(p), adjacency, off_of, alive)
        if seed is None:
            covered[p] = True
            continue
        body = _grow(n, s, s_off, seed)
        covered |= body
        bodies.append(body)
        if len(bodies) == 1 and np.array_equal(body, alive):
            return Held(alive, reason)  # certified rigid: the shipped families end here
    keep = max(bodies, key=lambda b: int(b.sum())) if bodies else np.zeros(n, dtype=bool)
    if keep.any() and zero_energy_modes(points[alive], _renumber(s, alive),
                                        rigid=keep[alive]) == RIGID_BODY_MODES:
        return Held(alive, reason)  # rigid, though not by Henneberg steps alone
    reason[alive & ~keep] = REASONS.index(HINGED)
    return Held(keep, reason)


def _renumber(springs: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """``springs`` among kept particles, in the kept particles' numbering."""
    new_id = np.cumsum(keep) - 1
    return new_id[springs]


def dropped_note(shape: str, kept: int, reasons: tuple[str, ...]) -> str:
    """One sentence on the particles left out (by reason), or "" when none was."""
    if not reasons:
        return ""
    counts = ", ".join(f"{reasons.count(r)} {r}" for r in REASONS if r in reasons)
    return (f"{shape}: {len(reasons)} of {kept + len(reasons)} lattice particles are not held"
            f" rigidly by the springs and were left out ({counts})")
