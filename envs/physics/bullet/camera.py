"""The Bullet rig's camera: TinyRenderer's picture of a :class:`SceneView`, in the
palette of ``envs/physics/render.py``, the object coloured by strain.

The camera sits on the -y side, a little above, aimed at the view's centre on the plane
y = 0 (the palms' and the object's middle), far enough that the whole window fits: the
ground, both palms and the object, lifted or not. TinyRenderer works in DIRECT mode. Its
picture is repainted by the segmentation mask: background and ground flat (the ground
beyond the object's far side is painted as background: a backdrop), the palms blue and
the object by :func:`softgrasp.envs.physics.render.node_strain`, both keeping TinyRenderer's
shading.
An object pixel's strain is that of the nodes nearest the surface point the depth buffer
puts under it (inverse-distance weighted), so the far side's nodes do not bleed through.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from softgrasp.envs.model.lattice import Lattice
from softgrasp.envs.physics.bullet.quiet import BulletClient
from softgrasp.envs.physics.bullet.quiet import pybullet as p
from softgrasp.envs.physics.render import (
    BACKGROUND,
    GROUND,
    PALM,
    SceneView,
    draw_overlays,
    node_strain,
    strain_colours,
)

_FOV_DEG = 4.0
"""Vertical field of view: narrow and far, so the view is nearly a parallel projection and
the palms (plates 20 cm deep along y) show as bars, not wedges."""
_PITCH_DEG = 12.0
"""How far above the horizontal the camera looks down: the ground's top is seen."""
_NEAR_FRACTION, _FAR_FACTOR = 0.5, 1.5
"""Clip planes, as multiples of the camera distance (the scene lies well inside)."""
_SHADE_FLOOR = 0.6
"""Darkest shade of a lit surface: its colour times this, at TinyRenderer's darkest."""
_STRAIN_NEIGHBOURS = 4


class CameraImage:
    """One TinyRenderer picture: RGB, body ids, and the projection that made it."""

    def __init__(self, client: BulletClient, view: SceneView, width: int, height: int) -> None:
        for name, v in (("width", width), ("height", height)):
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name}={v!r} must be a positive integer of pixels")
        self.width, self.height = int(width), int(height)
        xc, zc = view.centre_m
        t = math.tan(math.radians(_FOV_DEG) / 2.0)
        aspect = width / height
        half_x = (view.x_max_m - view.x_min_m) / 2.0
        half_z = (view.z_max_m - view.z_min_m) / 2.0
        d = max(half_z / t, half_x / (t * aspect))
        pitch = math.radians(_PITCH_DEG)
        eye = [xc, -d * math.cos(pitch), zc + d * math.sin(pitch)]
        vm = client.computeViewMatrix(eye, [xc, 0.0, zc], [0.0, 0.0, 1.0])
        pm = client.computeProjectionMatrixFOV(fov=_FOV_DEG, aspect=aspect,
                                               nearVal=_NEAR_FRACTION * d,
                                               farVal=_FAR_FACTOR * d)
        # pybullet's matrices are column-major 16-tuples.
        self._clip = np.asarray(pm).reshape(4, 4).T @ np.asarray(vm).reshape(4, 4).T
        _, _, rgba, depth, seg = client.getCameraImage(
            self.width, self.height, vm, pm, renderer=p.ER_TINY_RENDERER, shadow=0)
        self.rgb = np.reshape(np.asarray(rgba, dtype=np.uint8),
                              (self.height, self.width, 4))[:, :, :3].copy()
        self.depth = np.reshape(np.asarray(depth, dtype=float), (self.height, self.width))
        self.segmentation = np.reshape(np.asarray(seg, dtype=np.int64),
                                       (self.height, self.width))

    def project(self, points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(column, row) floats of world points (M, 3)."""
        h = np.c_[points_m, np.ones(len(points_m))] @ self._clip.T
        ndc = h[:, :3] / h[:, 3:4]
        return (ndc[:, 0] + 1.0) / 2.0 * self.width, (1.0 - ndc[:, 1]) / 2.0 * self.height

    def unproject(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(M, 3) world points that the depth buffer puts under pixels (rows, cols)."""
        ndc = np.c_[(cols + 0.5) / self.width * 2.0 - 1.0,
                    1.0 - (rows + 0.5) / self.height * 2.0,
                    self.depth[rows, cols] * 2.0 - 1.0, np.ones(len(rows))]
        w = ndc @ np.linalg.inv(self._clip).T
        return w[:, :3] / w[:, 3:4]

    def project_plane(self, x_m: np.ndarray, z_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``softgrasp.envs.physics.render.Projector``: world (x, 0, z) to (column, row)."""
        return self.project(np.c_[x_m, np.zeros(len(x_m)), z_m])


def _shade(rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(M, 1) shade factors of the masked pixels: TinyRenderer's brightness, rescaled to
    [``_SHADE_FLOOR``, 1] over them."""
    lum = rgb[mask].astype(float).mean(axis=1)
    top = max(float(lum.max()), 1.0)
    return (_SHADE_FLOOR + (1.0 - _SHADE_FLOOR) * lum / top)[:, None]


def render_scene(client: BulletClient, view: SceneView, nodes_m: np.ndarray, lattice: Lattice,
                 bodies: tuple[int, int, int], width: int,
                 height: int) -> tuple[np.ndarray, np.ndarray]:
    """(height, width, 3) uint8 frame and (height, width) body ids (-1: background) of the
    scene in ``view``; ``bodies`` are the (ground, rig, soft body) ids, ``nodes_m`` the
    soft body's nodes in lattice order."""
    ground, rig, soft = bodies
    cam = CameraImage(client, view, width, height)
    seg, raw = cam.segmentation, cam.rgb
    frame = np.empty_like(raw)
    frame[:] = BACKGROUND
    floor = seg == ground
    frame[floor] = GROUND
    # Past the object's far side the ground is a backdrop: without this cut the floor,
    # 1 m deep, would fill the picture up to its horizon and hide the lift.
    rows, cols = np.nonzero(floor)
    far = cam.unproject(rows, cols)[:, 1] > lattice.points[:, 1].max() + lattice.alpha_m
    frame[rows[far], cols[far]] = BACKGROUND
    palm = seg == rig
    if palm.any():
        frame[palm] = np.round(np.array(PALM) * _shade(raw, palm)).astype(np.uint8)
    body = seg == soft
    if body.any():
        rows, cols = np.nonzero(body)
        surface = cam.unproject(rows, cols)
        k = min(_STRAIN_NEIGHBOURS, len(nodes_m))
        dist, idx = cKDTree(nodes_m).query(surface, k=k)
        dist, idx = dist.reshape(len(rows), k), idx.reshape(len(rows), k)
        w = 1.0 / np.maximum(dist, 1e-6 * lattice.alpha_m) ** 2
        strain = (node_strain(lattice, nodes_m)[idx] * w).sum(axis=1) / w.sum(axis=1)
        colour = strain_colours(strain, lattice.spec.strain_limit) * _shade(raw, body)
        frame[body] = np.round(colour).astype(np.uint8)
    draw_overlays(frame, view, cam.project_plane, lattice.spec.strain_limit)
    return frame, seg


class CameraViews:
    """``render_rgb`` and ``segmentation`` of :class:`BulletBackend`, which it is mixed
    into: they read the backend's world (client, body ids, nodes, lattice)."""

    def _camera_image(self, width: int, height: int,
                      view: SceneView | None) -> tuple[np.ndarray, np.ndarray]:
        self._require_reset()
        assert self._lattice is not None
        view = view or SceneView.around(self._lattice.points, width=width, height=height)
        return render_scene(self.client, view, self._read_nodes(), self._lattice,
                            (self._ground, self._rig, self._soft), width, height)

    def render_rgb(self, width: int = 320, height: int = 240,
                   view: SceneView | None = None) -> np.ndarray:
        """An (height, width, 3) uint8 frame of ``view`` (default: around the rest shape):
        ground, palms and the object coloured by strain (``render_scene``;
        TinyRenderer, which works in DIRECT mode)."""
        return self._camera_image(width, height, view)[0]

    def segmentation(self, width: int = 320, height: int = 240,
                     view: SceneView | None = None) -> np.ndarray:
        """(height, width) body ids seen from the ``render_rgb`` camera (-1: background);
        compare with :attr:`object_id` and :attr:`rig_id`."""
        return self._camera_image(width, height, view)[1]
