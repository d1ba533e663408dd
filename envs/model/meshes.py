"""Mesh files as objects: read with their seams closed, and an inside test with no random ray.

Reading. Exporters split a closed surface at texture and normal seams (a vertex per uv or
normal), so the file holds open edges that are not holes. A mesh that is not watertight as
read has those seams merged, then near-duplicate vertices (a millionth of its size apart);
one that is still open is refused with what does work. A watertight file is used as read.

Inside test. trimesh's ray test re-casts ambiguous rays in a direction drawn from OS entropy,
so one mesh gave different lattices in different processes; and its parity rule under-fills
overlapping bodies (a convex decomposition's hulls). Here a single body keeps the ray test in
trimesh's fixed direction, and only the points whose rays disagree are decided by the
generalized winding number (exact, no ray); a mesh of several bodies is decided by the
winding number throughout: inside any hull is inside (the union), inside an inverted inner
shell is outside (a cavity). The same file gives the same lattice in every process.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

# trimesh's own default ray direction (trimesh.ray.ray_util.contains_points).
_RAY_DIRECTION = np.array([0.4395064455, 0.617598629942, 0.652231566745])
# Vertices closer than this share of the mesh's largest extent are one vertex.
_NEAR_DUPLICATE = 1e-6
# Points x faces evaluated at once by the winding number (about 24 MB per array).
_WINDING_CHUNK = 1_000_000
# Cells per axis of the grid that measures a multi-body mesh's union volume.
_VOLUME_CELLS = 40
_FIXES = ("convex hull (trimesh.convex.convex_hull(mesh).export(path)), which is always"
          " closed, or a mesh repaired in a mesh editor (e.g. Blender's 3D-Print toolbox)")


def load(path: str):
    """The triangle mesh in ``path``, closed at its seams (see the module docstring)."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"mesh_path={path!r} does not exist or is not a file")
    try:
        return _load_cached(str(p.resolve()), p.stat().st_mtime_ns)
    except ValueError:
        raise
    except Exception as exc:  # trimesh raises many types for a bad file
        raise ValueError(f"mesh_path={path!r} could not be read as a mesh: {exc}") from exc


@functools.lru_cache(maxsize=32)
def _load_cached(path: str, mtime_ns: int):  # noqa: ARG001 - mtime keys the cache
    import trimesh

    mesh = trimesh.load(path, force="mesh")
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"mesh_path={path!r} holds no triangle mesh that trimesh can read")
    if not mesh.is_watertight:
        mesh = close_seams(mesh)
    return mesh


def close_seams(mesh):
    """A copy of ``mesh`` with texture/normal seams and near-duplicate vertices merged."""
    import trimesh

    merged = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    merged.merge_vertices(merge_tex=True, merge_norm=True)
    if merged.is_watertight:
        return merged
    scale = float(np.max(mesh.extents)) if len(mesh.vertices) else 0.0
    if scale > 0 and math.isfinite(scale):
        digits = max(int(-math.floor(math.log10(_NEAR_DUPLICATE * scale))), 0)
        merged.merge_vertices(merge_tex=True, merge_norm=True, digits_vertex=digits)
    return merged


def check_closed(path: str) -> None:
    """Raise ``ValueError`` naming the file and what works when it is not a closed surface."""
    import trimesh

    mesh = load(path)
    if mesh.is_watertight:
        return
    edges = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
    raise ValueError(
        f"mesh_path={path!r} is not watertight: {len(edges)} edge(s) stay open after"
        " merging texture and normal seams and near-duplicate vertices, so no inside test"
        f" holds; use its {_FIXES}"
    )


def contains(mesh, points: np.ndarray) -> np.ndarray:
    """Inside test for (N, 3) points, the same in every process (see the module docstring)."""
    p = np.atleast_2d(np.asarray(points, dtype=float))
    out = np.zeros(len(p), dtype=bool)
    lo, hi = mesh.bounds
    box = np.all((p > lo) & (p < hi), axis=1)  # strict, as trimesh's own test
    if not box.any():
        return out
    if mesh.body_count > 1:
        out[box] = winding_number(mesh, p[box]) > 0.5
        return out
    inside, broken = _ray_test(mesh, p[box])
    if broken.any():
        inside[broken] = winding_number(mesh, p[box][broken]) > 0.5
    out[box] = inside
    return out


def _ray_test(mesh, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """trimesh's parity test along its fixed direction, both ways; and the points whose two
    rays disagree with neither in free space (trimesh's "broken" ones)."""
    d = np.tile(_RAY_DIRECTION, (len(p), 1))
    _, index_ray, _ = mesh.ray.intersects_location(
        np.vstack((p, p)), np.vstack((d, -d)), multiple_hits=True)
    hits = np.bincount(index_ray, minlength=2 * len(p)).reshape(2, -1)
    odd = hits % 2 == 1
    agree = odd[0] == odd[1]
    broken = ~agree & ~(hits == 0).any(axis=0)
    return odd[0] & agree, broken


def winding_number(mesh, points: np.ndarray) -> np.ndarray:
    """The generalized winding number of (N, 3) points: 1 inside a closed outward surface,
    0 outside, 2 where two bodies overlap (solid angles, Van Oosterom and Strackee 1983)."""
    sign = -1.0 if mesh.volume < 0 else 1.0
    if mesh.body_count <= 1:
        return sign * _solid_angles(np.asarray(mesh.triangles, dtype=float), points)
    out = np.zeros(len(points))
    for body in mesh.split(only_watertight=False):  # a closed body adds 0 outside its box
        lo, hi = body.bounds
        near = np.all((points >= lo) & (points <= hi), axis=1)
        if near.any():
            out[near] += _solid_angles(np.asarray(body.triangles, dtype=float), points[near])
    return sign * out


def _solid_angles(tri: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Sum over the (F, 3, 3) triangles of each point's solid angle, over 4 pi."""
    out = np.empty(len(points))
    step = max(_WINDING_CHUNK // max(len(tri), 1), 1)
    for s in range(0, len(points), step):
        q = points[s:s + step, None, None, :]
        a, b, c = (tri[None, :, k, :] - q[:, :, 0, :] for k in range(3))
        la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
        det = np.einsum("nfi,nfi->nf", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("nfi,nfi->nf", a, b) * lc
               + np.einsum("nfi,nfi->nf", a, c) * lb + np.einsum("nfi,nfi->nf", b, c) * la)
        out[s:s + step] = np.arctan2(det, den).sum(axis=1) / (2.0 * math.pi)
    return out


def union_fill(path: str) -> float | None:
    """For a file of several bodies, the share of its bounding box their union fills
    (measured on a fixed grid of cell centres, so overlapping hulls count once; it does not
    change when the axes are scaled); None for one body, whose own volume is exact."""
    mesh = load(path)
    return _union_fill_cached(str(Path(path).resolve()), Path(path).stat().st_mtime_ns) if (
        mesh.body_count > 1) else None


@functools.lru_cache(maxsize=32)
def _union_fill_cached(path: str, mtime_ns: int) -> float:  # noqa: ARG001 - mtime keys it
    mesh = load(path)
    lo, hi = mesh.bounds
    cells = (np.arange(_VOLUME_CELLS) + 0.5) / _VOLUME_CELLS
    axes = [lo[a] + cells * (hi[a] - lo[a]) for a in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    return float(np.mean(winding_number(mesh, grid) > 0.5))
