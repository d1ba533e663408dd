"""What a frame of the rig shows, shared by both backends, and the particle side view.

A frame is a fixed window on the x–z plane (:class:`SceneView`): the ground, both palms
and the whole object, with room above it for the lift, so the object is seen leaving the
ground. It does not follow the object: frames of one trial line up into a video
(``envs/rig/video.py``). The object is coloured by its local compressive strain
(:func:`node_strain`, :func:`strain_colours`): pale yellow unstrained, through orange, to
red at the object's crush limit ``spec.strain_limit``; a strip at the top left shows the
scale, from 0% to that limit in percent. A dashed line marks the lift height h above the
ground ("lift h"), a black bar in the ground is 1 cm long ("1 cm"). The labels are drawn
into the frame (``envs/physics/frame_labels.py``), so a saved frame or video carries them.

PyBullet draws the scene with its TinyRenderer (``envs/physics/bullet/camera.py``) and
repaints it in this palette; ``ParticleBackend.render_rgb`` draws it with
:func:`render_side_view`, NumPy alone: the lattice's surface triangles (those of its
tetrahedra, as Bullet loads them) at the particles' positions, farthest first.
:func:`pixel_classes` tells the palette's colours apart (the render tests use it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from softgrasp.envs.model.lattice import Lattice
from softgrasp.envs.physics.base import Sensors
from softgrasp.envs.physics.frame_labels import draw_text, label_scale, text_size

BACKGROUND = (236, 240, 246)
GROUND = (150, 150, 150)
PALM = (60, 90, 210)
MARK = (20, 20, 20)
# The strain colour map: unstrained, half the crush limit, at (and past) the crush limit.
STRAIN_ANCHORS = np.array([(250, 228, 120), (242, 140, 40), (190, 20, 30)], dtype=float)
# Room around the object's rest box, as a fraction of its largest size (lift included).
_VIEW_PAD_FRACTION = 0.45
# Ground shown below z = 0, as a fraction of the pad.
_GROUND_BAND_FRACTION = 0.6
# TrialSettings().lift_height_m: the headroom of a view made without a trial's own height.
DEFAULT_LIFT_HEADROOM_M = 0.05
PALM_DRAW_THICKNESS_M = 0.01
"""Drawn palm thickness (the particle backend's palms are planes; Bullet's are 1 cm)."""
SCALE_BAR_M = 0.01
LIFT_LABEL = "lift h"
"""The dashed line's name: the lift height h of the trial (TrialSettings.lift_height_m)."""
# Legend strip and marks, as fractions of the frame.
_LEGEND_W, _LEGEND_H, _LEGEND_MARGIN = 0.22, 0.04, 0.03
_DASH_PX = 6
_LABEL_GAP = 2
"""Space between a label and what it names (or the next line of text), in strokes."""
# Surface shading: a face turned fully away from the light is this much darker.
_SHADE_DEPTH = 0.35
# Towards the light, from the object: the camera's side (-y), from above and the left.
_LIGHT = (-0.3, -1.0, 0.6)


@dataclass(frozen=True)
class SceneView:
    """The window of the world a frame shows: x across (palm 0 on the left), z up, m.

    Its aspect ratio matches the frame's, so a metre is as many pixels across as up.
    """

    x_min_m: float
    x_max_m: float
    z_min_m: float
    z_max_m: float
    lift_height_m: float = DEFAULT_LIFT_HEADROOM_M
    """Where the dashed line is drawn: the height h the trial lifts by."""

    def __post_init__(self) -> None:
        if not (self.x_max_m > self.x_min_m and self.z_max_m > self.z_min_m):
            raise ValueError(f"{self!r}: the window must have x_max > x_min and z_max > z_min")

    @classmethod
    def around(cls, rest_points_m: np.ndarray, lift_height_m: float = DEFAULT_LIFT_HEADROOM_M,
               width: int = 320, height: int = 240) -> SceneView:
        """The window that frames an object resting as ``rest_points_m`` (N, 3), the palms
        on both sides of it, the ground, and the object lifted by ``lift_height_m``."""
        lo, hi = rest_points_m.min(axis=0), rest_points_m.max(axis=0)
        half_w = (hi[0] - lo[0]) / 2.0 + PALM_DRAW_THICKNESS_M
        top = hi[2] + max(lift_height_m, 0.0)
        pad = _VIEW_PAD_FRACTION * max(2.0 * half_w, top)
        x0, x1 = -half_w - pad, half_w + pad
        z0, z1 = -_GROUND_BAND_FRACTION * pad, top + pad
        # Widen whichever span is short of the frame's aspect ratio, about its centre.
        aspect = width / height
        if (x1 - x0) / (z1 - z0) < aspect:
            grow = ((z1 - z0) * aspect - (x1 - x0)) / 2.0
            x0, x1 = x0 - grow, x1 + grow
        else:
            grow = ((x1 - x0) / aspect - (z1 - z0)) / 2.0
            z0, z1 = z0 - grow / 2.0, z1 + 1.5 * grow  # more sky than ground
        return cls(float(x0), float(x1), float(z0), float(z1), float(lift_height_m))

    @property
    def centre_m(self) -> tuple[float, float]:
        return (self.x_min_m + self.x_max_m) / 2.0, (self.z_min_m + self.z_max_m) / 2.0

    def to_px(self, x_m: np.ndarray, z_m: np.ndarray, width: int,
              height: int) -> tuple[np.ndarray, np.ndarray]:
        """(column, row) floats of world points in a width x height frame (row 0 on top)."""
        col = (np.asarray(x_m) - self.x_min_m) / (self.x_max_m - self.x_min_m) * width
        row = (self.z_max_m - np.asarray(z_m)) / (self.z_max_m - self.z_min_m) * height
        return col, row


def node_strain(lattice: Lattice, points_m: np.ndarray) -> np.ndarray:
    """(N,) local compressive strain of each node: the largest (l0 - l) / l0 among the
    springs that meet at it (positive: squeezed; negative when all of them stretch).

    The largest, not the mean: a node squeezed along x bulges along y and z, and a mean
    would cancel the squeeze against the bulge. Its x-springs' strain is the squeeze strain
    that ``spec.strain_limit`` bounds (``softgrasp.envs.rig.trial.squeeze_strain``), so the two
    read on
    one scale."""
    a, b = lattice.springs[:, 0], lattice.springs[:, 1]
    length = np.linalg.norm(points_m[a] - points_m[b], axis=1)
    strain = (lattice.rest_lengths - length) / lattice.rest_lengths
    out = np.full(lattice.num_particles, -np.inf)
    np.maximum.at(out, a, strain)
    np.maximum.at(out, b, strain)
    return np.where(np.isfinite(out), out, 0.0)  # a node without springs: unstrained


def strain_colours(strain: np.ndarray, strain_limit: float) -> np.ndarray:
    """(N, 3) float RGB of each strain on the map: 0 (or stretched) pale yellow, half the
    crush limit orange, the limit and beyond red."""
    u = np.clip(np.asarray(strain, dtype=float) / strain_limit, 0.0, 1.0) * 2.0
    i = np.minimum(u.astype(int), 1)
    f = (u - i)[:, None]
    return STRAIN_ANCHORS[i] * (1.0 - f) + STRAIN_ANCHORS[i + 1] * f


Projector = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
"""Maps world (x, z) at y = 0 to frame (column, row) floats."""


def draw_overlays(frame: np.ndarray, view: SceneView, project: Projector,
                  strain_limit: float) -> None:
    """In place: the strain legend (top left, 0% to the object's crush limit
    ``strain_limit``), the 1 cm scale bar (in the ground, at the object's depth) and a
    dashed line at the view's lift height h, where ``project`` puts world points of the
    plane y = 0; each labelled (:mod:`softgrasp.envs.physics.frame_labels`) where the frame
    is large enough for text."""
    height, width = frame.shape[:2]
    lw, lh = max(int(_LEGEND_W * width), 2), max(int(_LEGEND_H * height), 1)
    m = max(int(_LEGEND_MARGIN * min(width, height)), 1)
    ramp = strain_colours(np.linspace(0.0, 1.0, lw), 1.0)
    frame[m:m + lh, m:m + lw] = np.round(ramp).astype(np.uint8)[None, :, :]
    frame[m + lh:m + lh + 1, m:m + lw] = MARK  # underline: the legend reads 0 → limit
    cols, rows = project(np.array([0.0, SCALE_BAR_M, view.x_min_m, view.x_max_m]),
                         np.array([0.0, 0.0, view.lift_height_m, view.lift_height_m]))
    bar = max(int(round(cols[1] - cols[0])), 1)
    r = int(np.clip((rows[0] + height) / 2.0, 0, height - 2))
    frame[r:r + 2, m:m + bar] = MARK
    row = int(round(rows[2]))
    lifted = view.lift_height_m > 0 and 0 <= row < height
    if lifted:
        c0, c1 = int(np.clip(cols[2], 0, width)), int(np.clip(cols[3], 0, width))
        for start in range(c0, c1, 2 * _DASH_PX):
            line = frame[row, start:min(start + _DASH_PX, c1)]
            # Only over the background: the line is behind the palms and the object.
            line[np.all(line == BACKGROUND, axis=-1)] = MARK
    s = label_scale(height)
    if not s:
        return
    gap, text_h = _LABEL_GAP * s, text_size("0", s)[1]
    _label_legend(frame, (m, m, lw, lh), strain_limit, s)
    draw_text(frame, f"{100 * SCALE_BAR_M:g} cm", m + bar + gap,
              int(np.clip(r + 1 - text_h // 2, 0, height - text_h)), MARK, s)
    if lifted:  # at the right end, above the line (below it where the frame's top is near)
        top = row - gap - s - text_h if row - gap - s - text_h >= 0 else row + gap
        draw_text(frame, LIFT_LABEL, width - m - text_size(LIFT_LABEL, s)[0], top, MARK, s,
                  BACKGROUND)


def strain_limit_label(strain_limit: float) -> str:
    """The number at the legend's red end: the crush limit in percent, two digits."""
    return f"{100 * strain_limit:.2g}%"


def _label_legend(frame: np.ndarray, box: tuple[int, int, int, int], strain_limit: float,
                  s: int) -> None:
    """Under the legend strip ``box`` (column, row, width, height), within its columns:
    ticks at both ends, "0%" and the crush limit under them, and "strain" and "limit" under
    the numbers; what does not fit is left out. Haloed: an open palm may stand behind."""
    col, row, lw, lh = box
    gap, text_h = _LABEL_GAP * s, text_size("0", s)[1]
    tick_row = row + lh + 1
    numbers_row = tick_row + gap + s
    words_row = numbers_row + text_h + gap
    limit = strain_limit_label(strain_limit)
    (zero_w, _), (limit_w, _) = text_size("0%", s), text_size(limit, s)
    if zero_w + gap + limit_w > lw:
        return
    for c in (col, col + lw - s):  # ticks at both ends: the numbers name them
        frame[tick_row:tick_row + gap, c:c + s] = MARK
    draw_text(frame, "0%", col, numbers_row, MARK, s, BACKGROUND)
    draw_text(frame, limit, col + lw - limit_w, numbers_row, MARK, s, BACKGROUND)
    (strain_w, _), (word_w, _) = text_size("strain", s), text_size("limit", s)
    if strain_w + gap + word_w <= lw:
        draw_text(frame, "strain", col, words_row, MARK, s, BACKGROUND)
        draw_text(frame, "limit", col + lw - word_w, words_row, MARK, s, BACKGROUND)
    elif strain_w <= lw:
        draw_text(frame, "strain", col, words_row, MARK, s, BACKGROUND)


_FACES: dict[int, tuple[Lattice, np.ndarray]] = {}
_FACES_KEPT = 16


def _surface_faces(lattice: Lattice) -> np.ndarray:
    """(F, 3) outward boundary triangles of the lattice's tetrahedra (remembered for a few
    lattices: a video draws one lattice many times)."""
    hit = _FACES.get(id(lattice))
    if hit is not None and hit[0] is lattice:
        return hit[1]
    faces = np.asarray(lattice.surface_mesh().faces)
    if len(_FACES) >= _FACES_KEPT:
        _FACES.clear()
    _FACES[id(lattice)] = (lattice, faces)
    return faces


def _draw_surface(frame: np.ndarray, view: SceneView, lattice: Lattice,
                  points_m: np.ndarray) -> None:
    """Paint the object's surface triangles seen from -y (a parallel projection along y),
    farthest first, each in the strain colour of its corners' mean, shaded by its normal."""
    height, width = frame.shape[:2]
    faces = _surface_faces(lattice)
    tri = points_m[faces]  # (F, 3 corners, 3)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(normal, axis=1)
    seen = (normal[:, 1] < 0) & (norm > 0)  # outward normals facing the camera at -y
    light = np.array(_LIGHT) / np.linalg.norm(_LIGHT)
    shade = 1.0 - _SHADE_DEPTH * (1.0 - np.clip(normal @ light / np.maximum(norm, 1e-30),
                                                 0.0, 1.0))
    strain = node_strain(lattice, points_m)[faces].mean(axis=1)
    colour = np.round(strain_colours(strain, lattice.spec.strain_limit)
                      * shade[:, None]).astype(np.uint8)
    cols, rows = view.to_px(tri[..., 0], tri[..., 2], width, height)
    for f in np.argsort(-tri[:, :, 1].mean(axis=1), kind="stable"):
        if not seen[f]:
            continue
        c, r = cols[f], rows[f]
        c0, c1 = max(int(np.floor(c.min())), 0), min(int(np.ceil(c.max())) + 1, width)
        r0, r1 = max(int(np.floor(r.min())), 0), min(int(np.ceil(r.max())) + 1, height)
        if c0 >= c1 or r0 >= r1:
            continue
        yy, xx = np.mgrid[r0:r1, c0:c1]
        px, py = xx + 0.5, yy + 0.5
        # Inside: the three edge functions share a sign (either winding).
        e = [(c[(i + 1) % 3] - c[i]) * (py - r[i]) - (r[(i + 1) % 3] - r[i]) * (px - c[i])
             for i in range(3)]
        inside = ((e[0] >= 0) & (e[1] >= 0) & (e[2] >= 0)) | (
            (e[0] <= 0) & (e[1] <= 0) & (e[2] <= 0))
        frame[yy[inside], xx[inside]] = colour[f]


def render_side_view(points_m: np.ndarray, sensors: Sensors, lattice: Lattice,
                     view: SceneView | None = None, width: int = 320, height: int = 240,
                     copy: int = 0) -> np.ndarray:
    """An (height, width, 3) uint8 side view of copy ``copy``, seen from -y: the ground,
    the palms and the object's surface at the particles ``points_m`` ((N, 3), lattice
    order), coloured by :func:`node_strain`.

    ``view`` defaults to :meth:`SceneView.around` the lattice's rest shape."""
    for name, v in (("width", width), ("height", height)):
        if not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{name}={v!r} must be a positive integer of pixels")
    view = view or SceneView.around(lattice.points, width=width, height=height)
    frame = np.empty((height, width, 3), dtype=np.uint8)
    frame[:] = BACKGROUND
    _draw_surface(frame, view, lattice, points_m)
    # The ground goes over the object: a bottom face resting on it is seen edge-on.
    ground_row = int(np.ceil(view.to_px(np.zeros(1), np.zeros(1), width, height)[1][0]))
    frame[max(0, min(height, ground_row)):, :] = GROUND
    # Palms: slabs outward of each face, from the lift's height (their lower edge rides on
    # the lift from just below the ground) to the top of the frame.
    lift = float(sensors.lift_z_m[copy])
    for i, face in enumerate(sensors.palm_x_m[copy]):
        outer = face - PALM_DRAW_THICKNESS_M if i == 0 else face + PALM_DRAW_THICKNESS_M
        pcols, prows = view.to_px(np.array([min(face, outer), max(face, outer)]),
                                  np.array([view.z_max_m, lift]), width, height)
        c0, c1 = (int(np.clip(round(c), 0, width)) for c in pcols)
        r1 = int(np.clip(round(prows[1]), 0, height))
        frame[:r1, c0:c1] = PALM
    draw_overlays(frame, view, lambda x, z: view.to_px(x, z, width, height),
                  lattice.spec.strain_limit)
    return frame


# -- telling the palette apart --------------------------------------------------------------
PIXEL_CLASSES = ("other", "background", "ground", "palm", "object")
_TOL = 24  # per-channel slack around a flat palette colour


def pixel_classes(frame: np.ndarray) -> np.ndarray:
    """(H, W) index into :data:`PIXEL_CLASSES` of each pixel of a rendered frame.

    Background and ground are flat colours; palms are blue (shaded: B well above R and G);
    the object is warm (R at least G and well above B: the strain map at any shade). The
    legend strip is object-coloured too: callers look inside the palms' span."""
    f = frame.astype(int)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    out = np.zeros(frame.shape[:2], dtype=np.int64)

    def near(colour: tuple[int, int, int]) -> np.ndarray:
        return np.all(np.abs(f - np.array(colour)) <= _TOL, axis=-1)

    out[near(BACKGROUND)] = PIXEL_CLASSES.index("background")
    out[near(GROUND)] = PIXEL_CLASSES.index("ground")
    out[(b > r + 60) & (b > g + 40)] = PIXEL_CLASSES.index("palm")
    out[(r >= g) & (r > b + 50)] = PIXEL_CLASSES.index("object")
    return out
