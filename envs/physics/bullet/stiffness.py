"""Ground-truth static stiffness D of the PyBullet soft body: its own spring network, solved.

``BulletBackend`` loads the lattice's tetrahedra (``Lattice.to_vtk_tetra``) as a mass-spring
soft body, so Bullet's network is not the lattice's Kelvin springs (``lattice.springs``,
which ``softgrasp.envs.model.stiffness`` solves for the particle backend) but:

* one link per **tetrahedron edge** (Bullet's VTK reader appends the six edges of every
  tet, each once: the ``Links:`` count it prints is the number of unique tet edges),
  stiffness ``springElasticStiffness`` = k;
* with ``useBendingSprings`` on, one **bending link** per pair of nodes exactly two links
  apart in that edge graph (``btSoftBody::generateBendingConstraints(2)``: pairs at graph
  distance 2), stiffness ``springBendingStiffness`` = ``bending_fraction`` k.

Every link is a linear spring k (|d| - l0) along its direction (``btDeformableMassSpringForce``),
l0 its rest length, so its linearized stiffness is k n n^T, exactly as for the lattice's
springs. D is then defined as in ``softgrasp.envs.model.stiffness`` (rigid plates normal to x that
grip, without slip, the nodes they meet first, closing symmetrically; no ground, no gravity,
no preload) and solved the same way: only the network differs. Bullet's nodes are the
lattice's particles in the same order, so the contact sets are the same.

In the material and target modes (``envs/model/materials.py``) Bullet's one k per body
cannot carry the lattice's per-spring constants: :func:`bullet_constants` instead scales it
so that this network's D equals the particle lattice's (the same E or target D on both
engines), and the dampers keep the lattice's mu/k.

Damping: Bullet damps every link, bending links too, with the one ``springDampingStiffness``
mu along the link (``btDeformableMassSpringForce::addScaledDampingForce`` with
``springDampingAllDirections=0``). Its object damping between the plates is then this
network solved with every link at mu, :func:`bullet_damping_n_s_per_m`, not the Kelvin
relation mu/k D, which holds only without bending links.

Why D differs between the backends in the paper mode: a Kuhn split of a cubic cell has
one body diagonal and six face diagonals per cell (every cell split the same way), the
lattice's Kelvin set has all 12 face diagonals (and the body diagonals where asked); the
bending links add long, soft struts. For the family objects Bullet's network is 0.53-0.78
times as stiff as the lattice's (``benchmarks/bench_bullet_d_truth.py``).
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.sparse as sp

from softgrasp.envs.model.lattice import Lattice
from softgrasp.envs.model.stiffness import (
    _assemble,
    _held,
    _unit_squeeze,
    static_stiffness_n_per_m,
)

# The six node pairs of a tetrahedron's edges.
_TET_EDGES = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))


def tet_edges(lattice: Lattice) -> np.ndarray:
    """(E, 2) unique tetrahedron edges (i < j), sorted: Bullet's elastic links."""
    tet = lattice.tetrahedra()
    pairs = np.concatenate([tet[:, [a, b]] for a, b in _TET_EDGES])
    return np.unique(np.sort(pairs, axis=1), axis=0)


def bending_pairs(num_nodes: int, edges: np.ndarray) -> np.ndarray:
    """(B, 2) node pairs (i < j) exactly two links apart in the graph of ``edges``:
    reachable through one common neighbour, not linked directly."""
    n = num_nodes
    adj = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    adj = ((adj + adj.T) > 0).astype(np.int64).tocsr()
    two = (adj @ adj).tocoo()
    keep = (two.row < two.col) & (np.asarray(adj[two.row, two.col]).ravel() == 0)
    pairs = np.stack([two.row[keep], two.col[keep]], axis=1)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


@functools.lru_cache(maxsize=16)
def bullet_constants(lattice: Lattice, bending_fraction: float,
                     damping_map: str = "per_link") -> tuple[float, float]:
    """(k, mu) of Bullet's elastic links for ``lattice``: the paper's k and mu, or in the
    material and target modes the k at which this network's D is the lattice's, with the
    lattice's mu / k (the module docstring). ``damping_map="object"`` (``BulletSettings``)
    instead takes the mu at which Bullet's own object damping, every link at mu, is
    mu / k D of this network. Cached per lattice object."""
    if lattice.uniform_springs:
        k = float(lattice.spring_stiffness_n_per_m)
        mu = float(lattice.spring_damping_n_s_per_m)
    else:
        unit = _network_d(lattice, *_links(lattice, bending_fraction, 1.0))
        k = static_stiffness_n_per_m(lattice) / unit
        mu = k * lattice.spring_damping_n_s_per_m / lattice.spring_stiffness_n_per_m
    if damping_map == "object" and mu > 0.0:
        pairs, stiff = _links(lattice, bending_fraction, k)
        kelvin = mu / k * _network_d(lattice, pairs, stiff)
        mu = kelvin / _network_d(lattice, pairs, np.ones(len(pairs)))
    return k, mu


def bullet_springs(lattice: Lattice, bending_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Bullet's links for ``lattice``: (S, 2) node pairs and (S,) stiffnesses, N/m (the tet
    edges at k, then, if ``bending_fraction`` > 0, the bending links at that fraction of k)."""
    return _links(lattice, bending_fraction, bullet_constants(lattice, bending_fraction)[0])


def _links(lattice: Lattice, bending_fraction: float, k: float) -> tuple[np.ndarray, np.ndarray]:
    edges = tet_edges(lattice)
    stiff = np.full(len(edges), k)
    if bending_fraction <= 0.0:
        return edges, stiff
    bend = bending_pairs(lattice.num_particles, edges)
    return (np.concatenate([edges, bend]),
            np.concatenate([stiff, np.full(len(bend), bending_fraction * k)]))


def network_stiffness_matrix(points_m: np.ndarray, pairs: np.ndarray,
                             stiffness_n_per_m: np.ndarray) -> sp.csr_matrix:
    """(3N, 3N) linearized stiffness of linear springs ``pairs`` at rest positions ``points_m``."""
    i, j = pairs[:, 0], pairs[:, 1]
    d = points_m[j] - points_m[i]
    n = d / np.linalg.norm(d, axis=1, keepdims=True)
    blocks = stiffness_n_per_m[:, None, None] * n[:, :, None] * n[:, None, :]
    return _assemble(i, j, blocks, len(points_m))


def bullet_static_stiffness_n_per_m(lattice: Lattice, bending_fraction: float) -> float:
    """D (N/m) of Bullet's network for ``lattice`` between rigid gripping x plates (the
    module docstring); ``bending_fraction`` as ``BulletSettings.bending_fraction``."""
    return _network_d(lattice, *bullet_springs(lattice, bending_fraction))


def _network_d(lattice: Lattice, pairs: np.ndarray, stiff: np.ndarray) -> float:
    k = network_stiffness_matrix(lattice.points, pairs, stiff)
    minus = _held(lattice)[0]
    return float((k @ _unit_squeeze(lattice, k))[3 * minus].sum())


def bullet_damping_n_s_per_m(lattice: Lattice, bending_fraction: float,
                             damping_map: str = "per_link") -> float:
    """Bullet's own object damping c (N·s/m) for ``lattice`` between rigid gripping x plates:
    its damper network, every link (tet edges and bending links) at the one mu, solved as D
    is (the module docstring). 0 for an undamped object."""
    k, mu = bullet_constants(lattice, bending_fraction, damping_map)
    if mu == 0.0:
        return 0.0
    pairs, _ = _links(lattice, bending_fraction, k)
    return mu * _network_d(lattice, pairs, np.ones(len(pairs)))
