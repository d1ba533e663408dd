"""An outside reference for the deformability D: linear-elastic finite elements (scikit-fem).

D is the slope of palm force over palm-gap reduction (section IV of the paper). Here the
object is a continuum of Young's modulus E and Poisson ratio nu instead of a lattice, squeezed
between two rigid flat plates normal to x that close symmetrically by a gap reduction delta
(each moves delta/2); small strain, no gravity, no preload. D = (force along x that one plate
exerts) / delta, in N/m.

**Plates.** ``"bonded"``: a node in contact has all three displacement components prescribed
(u_x follows the plate, u_y = u_z = 0 from the rest pose): stick friction. ``"frictionless"``:
only u_x is prescribed there.

**Shapes** (``size_m`` is always the full x, y, z extents). ``"box"``: the x faces are glued
to the plates from the start, so D does not depend on delta; frictionless D = E A / L exactly.
``"cylinder"`` (axis along y, diameter = x size = z size, length = y size) meets each plate
along a line on its side, ``"sphere"`` at a point. Their contact patches grow with delta, so
the force is not linear in it (Hertz: F ~ delta^1.5 for the sphere): :func:`plate_force_curve_n`
gives F(delta), :func:`plate_stiffness_n_per_m` the secant F / delta at one gap. The contact
is unilateral, solved by an active-set iteration: a node whose x would pass the plate gets u_x
prescribed to it (and u_y = u_z = 0 when bonded), a node the plate would pull on is released,
until the set no longer changes.

**Discretization.** Quadratic (P2) elements. Box and cylinder: tetrahedra on the eighth
x, y, z >= 0 with symmetry planes (u_x = 0 on x = 0, u_y = 0 on y = 0, u_z = 0 on z = 0),
which also remove the six rigid modes without carrying any plate force; the plate force is
four times the eighth's. Sphere: the problem is axisymmetric about x and is solved so reduced,
exactly, on triangles of the quarter disk x, r >= 0 (u_r = 0 on the axis). The cylinder's
cross section and the sphere's meridian are refined towards the contact so that every patch
between the smallest and the largest gap asked for has ``cells_per_side`` elements across its
radius (Hertz's sqrt(R delta / 2)). Contact uses the exact compliance of the candidate surface
nodes (one factorization, one solve per candidate), so a whole force curve costs one mesh.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from softgrasp.envs.util.validation import (
    POSITIVE,
    Bounds,
    check_choice,
    check_range,
    check_sequence,
)

SHAPES = ("box", "cylinder", "sphere")
PLATES = ("bonded", "frictionless")
# Element size grows away from the contact by this fraction of the distance to it: a mild
# grading that keeps P2 triangles well shaped after red-green refinement.
_GRADING = 0.35
# Surface nodes whose rest gap to the plate is below this multiple of the largest plate travel
# can enter contact; the patch of a convex body never reaches them (rest gap r^2 / 2R is at
# most the travel inside a Hertz patch).
_CANDIDATE_GAP_FACTOR = 1.5
_MAX_ACTIVE_SET_ITERATIONS = 60
# cells_per_side when none is given: the cylinder is the one 3D contact problem, several times
# dearer per level and within 0.2% of the next level at 4 (docs/fem_reference.md).
DEFAULT_CELLS_PER_SIDE = {"box": 8, "cylinder": 4, "sphere": 8}


def _skfem() -> Any:
    try:
        import skfem
        import skfem.models.elasticity
    except ImportError as err:
        raise ImportError("scikit-fem is not installed (needed by"
                          " softgrasp.envs.model.fem_reference): pip install 'softgrasp[fem]'"
                          ) from err
    return skfem


def _check(shape: str, size_m: Sequence[float], youngs_modulus_pa: float,
           poisson_ratio: float, plates: str, cells_per_side: int) -> tuple[float, float, float]:
    check_choice("shape", shape, SHAPES)
    check_choice("plates", plates, PLATES)
    size = check_sequence("size_m", list(size_m), POSITIVE, "extents x, y, z in m")
    if len(size) != 3:
        raise ValueError(f"size_m={size_m!r} must hold three extents x, y, z in m")
    round_axes = {"cylinder": "xz", "sphere": "xyz"}.get(shape, "x")
    if any(not math.isclose(size[0], size["xyz".index(a)], rel_tol=1e-9) for a in round_axes):
        raise ValueError(f"size_m={size_m!r}: a {shape}'s {', '.join(round_axes)} sizes are"
                         " its diameter and must be equal")
    check_range("youngs_modulus_pa", youngs_modulus_pa, POSITIVE)
    # nu = 0.5 is incompressible: the displacement elements lock and lambda is infinite.
    check_range("poisson_ratio", poisson_ratio, Bounds(-1.0, 0.5, False, False))
    check_range("cells_per_side", cells_per_side, Bounds(2, 64, integer=True))
    return float(size[0]), float(size[1]), float(size[2])


def _check_gaps(gaps_m: Sequence[float], size: tuple[float, float, float]) -> np.ndarray:
    # Beyond a fifth of the object the small-strain model is no reference for anything.
    gaps = check_sequence("gaps_m", [float(g) for g in np.ravel(gaps_m)],
                          Bounds(0.0, 0.2 * size[0], False, False), "gap reductions in m")
    return np.array(gaps)


def hertz_plate_force_n(youngs_modulus_pa: float, poisson_ratio: float, radius_m: float,
                        gap_reduction_m: float) -> float:
    """Hertz force of an elastic sphere of radius R between two rigid flat plates, in N.

    Each contact takes half the gap reduction as its approach w = delta / 2, and
    F = 4/3 E* sqrt(R) w^1.5 with E* = E / (1 - nu^2) (the plate is rigid)."""
    e_star = youngs_modulus_pa / (1.0 - poisson_ratio**2)
    return 4.0 / 3.0 * e_star * math.sqrt(radius_m) * (0.5 * gap_reduction_m) ** 1.5


def hertz_secant_n_per_m(youngs_modulus_pa: float, poisson_ratio: float, radius_m: float,
                         gap_reduction_m: float) -> float:
    """Hertz's secant D = F / delta of the sphere between plates, in N/m."""
    force = hertz_plate_force_n(youngs_modulus_pa, poisson_ratio, radius_m, gap_reduction_m)
    return force / gap_reduction_m


@dataclass(frozen=True)
class _Problem:
    """A discretized part of the object: what the contact solve needs, nothing of the mesh."""

    stiffness: Any  # sparse (n, n), N/m
    fixed: np.ndarray  # dofs held at zero by symmetry (and the axis)
    normal: np.ndarray  # (k,) x dof of each plate-candidate node
    tangential: np.ndarray  # (k, t) its other free dofs; -1 where held by symmetry
    rest_gap_m: np.ndarray  # (k,) distance from the node to the plate's rest plane
    force_factor: float  # full plate force / the modelled part's plate force


def _plate_problem(skfem: Any, mesh: Any, element: Any, form: Any, tol_m: float,
                   on_curve: Any, half_x_m: float, gap_cut_m: float,
                   fixed_axes: Sequence[int], force_factor: float) -> _Problem:
    """Assemble ``form`` and pick the candidate nodes: on facets where ``on_curve(p)`` holds
    for every vertex, with rest gap below ``gap_cut_m``."""
    basis = skfem.Basis(mesh, skfem.ElementVector(element), intorder=2)
    stiffness = skfem.asm(form, basis)
    x = basis.doflocs
    comps = basis.split_indices()
    fixed = np.concatenate([comps[a][np.abs(x[a, comps[a]]) < tol_m] for a in fixed_axes])
    facets = mesh.boundary_facets()
    facets = facets[np.all(on_curve(mesh.p[:, mesh.facets[:, facets]]), axis=0)]
    surface = np.intersect1d(basis.get_dofs(facets=facets).all(), comps[0])
    gap = half_x_m - x[0, surface]
    normal = surface[gap < gap_cut_m]
    node = np.searchsorted(comps[0], normal)
    others = np.stack([comps[a][node] for a in range(1, len(comps))], axis=1)
    others[np.isin(others, fixed)] = -1
    return _Problem(stiffness, fixed, normal, others, half_x_m - x[0, normal], force_factor)


def _quarter_disk(skfem: Any, radius_m: float, h_far_m: float, patch_m: tuple[float, float],
                  cells_per_radius: int) -> Any:
    """Triangles of the quarter disk a, b >= 0, refined towards the point (R, 0).

    At distance d from it the element size is max(d, smallest patch) / ``cells_per_radius``
    out to the largest patch (so every patch between the two has that many elements across
    its radius), and grows by ``_GRADING`` per unit distance beyond, up to ``h_far_m``."""
    c = radius_m / math.sqrt(2.0)
    p = np.array([[0.0, radius_m, c, 0.0], [0.0, 0.0, c, radius_m]])
    mesh = skfem.MeshTri(p, np.array([[0, 1, 2], [0, 2, 3]]).T)

    def projected(m: Any) -> Any:
        # New midpoints of arc facets lie inside the circle; put them back on it.
        f = m.boundary_facets()
        ends = m.p[:, m.facets[:, f]]
        on_axis = np.any(np.all(np.abs(ends) < 1e-9 * radius_m, axis=1), axis=0)
        nodes = np.unique(m.facets[:, f[~on_axis]])
        q = m.p.copy()
        q[:, nodes] *= radius_m / np.linalg.norm(q[:, nodes], axis=0)
        return skfem.MeshTri(q, m.t)

    corner = np.array([[radius_m], [0.0]])
    while True:
        v = mesh.p[:, mesh.t]
        size = np.max([np.linalg.norm(v[:, i] - v[:, (i + 1) % 3], axis=0) for i in range(3)],
                      axis=0)
        dist = np.linalg.norm(v.mean(axis=1) - corner, axis=0)
        near = np.clip(dist, *patch_m) / cells_per_radius
        target = np.minimum(h_far_m, near + _GRADING * np.maximum(dist - patch_m[1], 0.0))
        marked = np.nonzero(size > target)[0]
        if marked.size == 0:
            return mesh
        mesh = projected(mesh.refined(marked))


def _extruded(skfem: Any, tri: Any, y_m: np.ndarray) -> Any:
    """Tetrahedra of the prism ``tri`` (in x, z) x ``y_m``: each prism splits into three
    along diagonals from the lower to the higher vertex number, so neighbours agree."""
    n2, layers = tri.p.shape[1], len(y_m)
    p = np.vstack([np.tile(tri.p[0], layers), np.repeat(y_m, n2), np.tile(tri.p[1], layers)])
    a, b, c = np.sort(tri.t, axis=0)
    tets = []
    for k in range(layers - 1):
        lo, hi = k * n2, (k + 1) * n2
        tets += [[a + lo, b + lo, c + lo, c + hi], [a + lo, b + lo, b + hi, c + hi],
                 [a + lo, a + hi, b + hi, c + hi]]
    return skfem.MeshTet(p, np.hstack([np.array(t) for t in tets]))


def _axisymmetric_form(skfem: Any, lam: float, mu: float,
                       core: tuple[float, float, float] = (0.0, 1.0, 0.0)) -> Any:
    """Linear elasticity in (x, r) coordinates for fields that do not depend on the angle;
    ``core`` = (fraction, modulus ratio, radius): a concentric core of that fraction of the
    radius, that much stiffer."""
    core_radius, ratio = core[0] * core[2], core[1]

    @skfem.BilinearForm
    def form(u: Any, v: Any, w: Any) -> Any:
        r = w.x[1]
        scale = np.where(np.hypot(w.x[0], r) < core_radius, ratio, 1.0)

        def strains(f: Any) -> tuple[Any, Any, Any, Any]:
            g = f.grad
            return g[0, 0], g[1, 1], f[1] / r, 0.5 * (g[0, 1] + g[1, 0])

        exx, err, ett, exr = strains(u)
        fxx, frr, ftt, fxr = strains(v)
        normal = lam * (exx + err + ett) * (fxx + frr + ftt) \
            + 2 * mu * (exx * fxx + err * frr + ett * ftt)
        return 2 * math.pi * r * scale * (normal + 4 * mu * exr * fxr)

    return form


def _box_core_form(skfem: Any, lam: float, mu: float, core_half_m: list[float],
                   ratio: float) -> Any:
    """Linear elasticity with a centred box core of half-extents ``core_half_m``, ``ratio``
    times as stiff."""
    from skfem.helpers import ddot, div, sym_grad

    @skfem.BilinearForm
    def form(u: Any, v: Any, w: Any) -> Any:
        inside = np.all([np.abs(w.x[a]) < core_half_m[a] for a in range(3)], axis=0)
        scale = np.where(inside, ratio, 1.0)
        return scale * (lam * div(u) * div(v) + 2.0 * mu * ddot(sym_grad(u), sym_grad(v)))

    return form


def _problem(skfem: Any, shape: str, size: tuple[float, float, float], lam: float, mu: float,
             cells_per_side: int, gaps: np.ndarray, core: tuple[float, float, float]
             ) -> _Problem:
    half = [0.5 * s for s in size]
    h_far = max(size) / cells_per_side
    tol = 1e-9 * max(size)
    elastic = skfem.models.elasticity.linear_elasticity(lam, mu)
    if shape == "box" and core[1] != 1.0:
        elastic = _box_core_form(skfem, lam, mu, [core[0] * h for h in half], core[1])
    if shape == "box":
        axes = [np.linspace(0.0, hs, max(1, math.ceil(hs / h_far)) + 1) for hs in half]
        return _plate_problem(skfem, skfem.MeshTet.init_tensor(*axes), skfem.ElementTetP2(),
                              elastic, tol, lambda q: np.abs(q[0] - half[0]) < tol, half[0],
                              tol, (0, 1, 2), 4.0)
    radius = half[0]
    w_max = 0.5 * float(gaps.max())
    # Hertz's contact radius sqrt(R w) bounds the patch (a line contact's is narrower).
    patch = (math.sqrt(radius * 0.5 * float(gaps.min())), math.sqrt(radius * w_max))
    tri = _quarter_disk(skfem, radius, h_far, patch, cells_per_side)
    cut = _CANDIDATE_GAP_FACTOR * w_max
    if shape == "sphere":
        return _plate_problem(skfem, tri, skfem.ElementTriP2(),
                              _axisymmetric_form(skfem, lam, mu, core), tol,
                              lambda q: np.abs(np.hypot(q[0], q[1]) - radius) < tol,
                              radius, cut, (0, 1), 1.0)
    # Along the axis the field hardly varies but at the free end, where the line contact
    # ends: layers twice the far-field size, thinning out quadratically towards that end
    # (4 layers instead of 2 moved D by 0.05% at cells_per_side 4).
    s = np.linspace(0.0, 1.0, max(2, math.ceil(half[1] / (2 * h_far))) + 1)
    y = half[1] * (1.0 - (1.0 - s) ** 2)
    return _plate_problem(skfem, _extruded(skfem, tri, y), skfem.ElementTetP2(), elastic, tol,
                          lambda q: np.abs(np.hypot(q[0], q[2]) - radius) < tol,
                          radius, cut, (0, 1, 2), 4.0)


def _factor(stiffness: Any, free: np.ndarray) -> Any:
    from scipy.sparse.linalg import splu

    # The stiffness is symmetric positive definite: a symmetric ordering with no pivoting
    # keeps SuperLU's fill several times below its default column ordering.
    return splu(stiffness[free][:, free].tocsc(), permc_spec="MMD_AT_PLUS_A",
                diag_pivot_thresh=0.0, options={"SymmetricMode": True})


def _glued_force_n(problem: _Problem, plates: str, travel_m: float) -> float:
    """Plate force when every candidate node is held by the plate (the box)."""
    n = problem.stiffness.shape[0]
    held = problem.normal
    if plates == "bonded":
        held = np.concatenate([held, problem.tangential[problem.tangential >= 0]])
    u = np.zeros(n)
    u[problem.normal] = -travel_m
    prescribed = np.union1d(problem.fixed, held)
    free = np.setdiff1d(np.arange(n), prescribed)
    u[free] = _factor(problem.stiffness, free).solve(
        -(problem.stiffness[free][:, prescribed] @ u[prescribed]))
    return problem.force_factor * float(-(problem.stiffness[problem.normal] @ u).sum())


def _compliance(problem: _Problem, dofs: np.ndarray) -> np.ndarray:
    """Displacement at ``dofs`` per unit force at ``dofs``, m/N: one solve per column."""
    n = problem.stiffness.shape[0]
    free = np.setdiff1d(np.arange(n), problem.fixed)
    lu = _factor(problem.stiffness, free)
    rows = np.searchsorted(free, dofs)
    out = np.empty((dofs.size, dofs.size))
    for start in range(0, dofs.size, 128):  # columns in blocks bound the dense memory
        cols = np.arange(start, min(start + 128, dofs.size))
        rhs = np.zeros((free.size, cols.size))
        rhs[rows[cols], np.arange(cols.size)] = 1.0
        out[:, cols] = lu.solve(rhs)[rows]
    return out


def _contact_forces_n(problem: _Problem, plates: str, travels_m: np.ndarray) -> np.ndarray:
    """Plate force at each plate travel w (half the gap reduction): active-set contact."""
    k = problem.normal.size
    tangential = problem.tangential if plates == "bonded" else problem.tangential[:, :0]
    dofs = np.concatenate([problem.normal, tangential[tangential >= 0]])
    owner = np.concatenate([np.arange(k), np.nonzero(tangential >= 0)[0]])
    compliance = _compliance(problem, dofs)
    forces = []
    active = np.zeros(k, dtype=bool)
    for travel in travels_m:
        target = np.zeros(dofs.size)  # held displacements: u_x to the plate, tangential 0
        target[:k] = problem.rest_gap_m - travel
        active |= problem.rest_gap_m < travel  # a larger travel keeps the last patch
        seen: set[bytes] = set()
        for _ in range(_MAX_ACTIVE_SET_ITERATIONS):
            held = active[owner]
            f = np.zeros(dofs.size)
            f[held] = np.linalg.solve(compliance[np.ix_(held, held)], target[held])
            u = compliance[:, held] @ f[held]
            pulling = active & (f[:k] > 0.0)  # the plate can only push (-x on the body)
            passing = ~active & (u[:k] > target[:k])
            if not (pulling.any() or passing.any()):
                break
            seen.add(active.tobytes())
            active = (active & ~pulling) | passing
            if active.tobytes() in seen:
                raise RuntimeError("the contact active set cycles: refine the mesh"
                                   " (cells_per_side) or change the gaps")
        else:
            raise RuntimeError(f"the contact active set did not settle in"
                               f" {_MAX_ACTIVE_SET_ITERATIONS} iterations")
        if np.any(problem.rest_gap_m[active] > 0.9 * _CANDIDATE_GAP_FACTOR * travels_m.max()):
            raise RuntimeError("the contact patch reached the edge of the candidate nodes")
        forces.append(problem.force_factor * float(-f[:k].sum()))
    return np.array(forces)


def plate_force_curve_n(shape: str, size_m: Sequence[float], youngs_modulus_pa: float,
                        poisson_ratio: float, plates: str, gaps_m: Sequence[float],
                        cells_per_side: int | None = None, core_fraction: float | None = None,
                        core_modulus_ratio: float = 1.0) -> np.ndarray:
    """Force along x that one plate exerts, in N, at each gap reduction in ``gaps_m`` (m).

    ``cells_per_side`` (default ``DEFAULT_CELLS_PER_SIDE[shape]``): elements across the
    largest extent away from the contact, and across the contact radius of every gap asked
    for (curved shapes). A box's force is exactly linear in the gap. A box or a sphere may
    hold a centred core, its own shape at ``core_fraction`` of its extents,
    ``core_modulus_ratio`` times as stiff (the modulus is read at each quadrature point)."""
    if cells_per_side is None:
        cells_per_side = DEFAULT_CELLS_PER_SIDE.get(shape, 8)
    size = _check(shape, size_m, youngs_modulus_pa, poisson_ratio, plates, cells_per_side)
    gaps = _check_gaps(gaps_m, size)
    skfem = _skfem()
    lam, mu = skfem.models.elasticity.lame_parameters(youngs_modulus_pa, poisson_ratio)
    core = (0.0, 1.0, 0.5 * size[0])  # (fraction, modulus ratio, radius)
    if core_fraction is not None:
        if shape == "cylinder":
            raise ValueError(f"core_fraction={core_fraction!r}: a core is modelled in the"
                             " box and the sphere, not a cylinder")
        check_range("core_fraction", core_fraction, Bounds(0.0, 1.0, False, False))
        check_range("core_modulus_ratio", core_modulus_ratio, POSITIVE)
        core = (float(core_fraction), float(core_modulus_ratio), 0.5 * size[0])
    problem = _problem(skfem, shape, size, lam, mu, cells_per_side, gaps, core)
    if shape == "box":
        return _glued_force_n(problem, plates, 0.5) * gaps
    order = np.argsort(gaps)
    forces = np.empty(gaps.size)
    forces[order] = _contact_forces_n(problem, plates, 0.5 * gaps[order])
    return forces


def plate_stiffness_n_per_m(shape: str, size_m: Sequence[float], youngs_modulus_pa: float,
                            poisson_ratio: float, plates: str = "bonded",
                            cells_per_side: int | None = None, gap_m: float = 1e-3,
                            core_fraction: float | None = None,
                            core_modulus_ratio: float = 1.0) -> float:
    """The deformability D, N/m: plate force over gap reduction.

    For the box it is the small-strain slope, independent of ``gap_m``; for the curved shapes
    it is the secant F / delta at the gap reduction ``gap_m`` (m). ``core_fraction`` and
    ``core_modulus_ratio``: a stiffer core (:func:`plate_force_curve_n`)."""
    force = plate_force_curve_n(shape, size_m, youngs_modulus_pa, poisson_ratio, plates,
                                [gap_m], cells_per_side, core_fraction, core_modulus_ratio)
    return float(force[0]) / gap_m
