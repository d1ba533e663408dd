"""A headless side view (the x–z plane) of the rig for backends without a renderer.

PyBullet draws itself with TinyRenderer; ``ParticleBackend.render_rgb`` draws with this,
which rasterizes the particles, the two palms and the ground with NumPy alone.
"""

from __future__ import annotations

import numpy as np

from envs.physics.base import Sensors

BACKGROUND = (245, 245, 240)
GROUND = (120, 100, 80)
PALM = (77, 102, 204)
OBJECT = (214, 90, 60)
# The view spans this many object widths around the object, so the palms stay in frame.
_VIEW_MARGIN = 1.6
_PALM_THICKNESS_FRACTION = 0.08
_DOT_RADIUS_PX = 3


def render_side_view(points_m: np.ndarray, sensors: Sensors, width: int = 320,
                     height: int = 240, copy: int = 0) -> np.ndarray:
    """An (height, width, 3) uint8 frame of copy ``copy``: particles, palms and ground."""
    frame = np.empty((height, width, 3), dtype=np.uint8)
    frame[:] = BACKGROUND
    lo, hi = points_m.min(axis=0), points_m.max(axis=0)
    span = _VIEW_MARGIN * max(hi[0] - lo[0], hi[2] - lo[2], 1e-3) * 1.5
    centre_x, centre_z = 0.0, (lo[2] + hi[2]) / 2.0
    scale = min(width, height) / span  # px per m

    def to_px(x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        col = np.round(width / 2 + (x - centre_x) * scale).astype(int)
        row = np.round(height / 2 - (z - centre_z) * scale).astype(int)
        return col, row

    _, ground_row = to_px(np.zeros(1), np.zeros(1))
    frame[max(0, min(height, int(ground_row[0]))):, :] = GROUND
    palm_t = _PALM_THICKNESS_FRACTION * span
    z_bottom = sensors.lift_z_m[copy] - 0.05 * span  # palms ride on the lift from z ~ 0
    z_top = z_bottom + 0.6 * span
    for i, face in enumerate(sensors.palm_x_m[copy]):
        outer = face - palm_t if i == 0 else face + palm_t
        c0, r0 = to_px(np.array([min(face, outer)]), np.array([z_top]))
        c1, r1 = to_px(np.array([max(face, outer)]), np.array([z_bottom]))
        frame[max(r0[0], 0):max(r1[0], 0), max(c0[0], 0):max(c1[0], 0)] = PALM
    cols, rows = to_px(points_m[:, 0], points_m[:, 2])
    yy, xx = np.mgrid[-_DOT_RADIUS_PX:_DOT_RADIUS_PX + 1, -_DOT_RADIUS_PX:_DOT_RADIUS_PX + 1]
    disc = (xx**2 + yy**2) <= _DOT_RADIUS_PX**2
    for dy, dx in zip(yy[disc], xx[disc], strict=True):
        r, c = rows + dy, cols + dx
        ok = (r >= 0) & (r < height) & (c >= 0) & (c < width)
        frame[r[ok], c[ok]] = OBJECT
    return frame
