"""The labels drawn into a rendered frame (envs/physics/frame_labels.py, render.py's
draw_overlays): the strain bar's gradient and numbers, "lift h" and "1 cm", on both
backends' frames, found in the pixels as the font's exact glyphs."""

from __future__ import annotations

import contextlib
import dataclasses

import numpy as np
import pytest
from numpy.lib.stride_tricks import sliding_window_view

from softgrasp.envs.model.lattice import discretize
from softgrasp.envs.model.objects import ObjectSpec
from softgrasp.envs.physics.bullet.backend import BulletBackend
from softgrasp.envs.physics.frame_labels import label_scale, text_mask, text_size
from softgrasp.envs.physics.particles.backend import ParticleBackend
from softgrasp.envs.physics.render import (
    LIFT_LABEL,
    MARK,
    PIXEL_CLASSES,
    STRAIN_ANCHORS,
    SceneView,
    pixel_classes,
    strain_limit_label,
)
from softgrasp.envs.rig.trial import TrialSettings

CUBE = ObjectSpec("box", (0.04, 0.04, 0.04), 0.1, 500.0)
ALPHA_M = 0.02  # 27 nodes: quick on both backends
W, H = 320, 240
LIFT_M = TrialSettings().lift_height_m
BACKENDS = {"particles": ParticleBackend, "bullet": BulletBackend}


def _frame(name: str, spec: ObjectSpec = CUBE, width: int = W, height: int = H) -> np.ndarray:
    with contextlib.closing(BACKENDS[name]()) as be:
        be.reset(spec, discretize(spec, alpha_m=ALPHA_M))
        view = SceneView.around(be.positions_m()[0], LIFT_M, width, height)
        return be.render_rgb(width, height, view)


def _find(frame: np.ndarray, text: str, scale: int = 1) -> list[tuple[int, int]]:
    """(row, column) of every place where ``text``'s glyphs stand in MARK, stroke for
    stroke: every stroke pixel MARK, every gap pixel of its box not."""
    pattern = text_mask(text, scale)
    mark = np.all(frame == np.array(MARK), axis=-1)
    windows = sliding_window_view(mark, pattern.shape)
    hit = np.all(windows[..., pattern], axis=-1) & ~np.any(windows[..., ~pattern], axis=-1)
    return [tuple(int(v) for v in rc) for rc in np.argwhere(hit)]


def _legend_strip(frame: np.ndarray) -> tuple[slice, slice]:
    """Rows and columns of the strain strip: the warm pixels of the frame's top-left corner."""
    corner = pixel_classes(frame[: H // 4, : W // 3]) == PIXEL_CLASSES.index("object")
    rows, cols = np.nonzero(corner)
    return slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1)


@pytest.mark.parametrize("name", sorted(BACKENDS))
def test_frame_carries_the_strain_bar_its_numbers_and_the_names(name: str) -> None:
    frame = _frame(name)
    assert frame.shape == (H, W, 3) and frame.dtype == np.uint8
    rows, cols = _legend_strip(frame)
    # The strip is the strain map from 0 (pale yellow) to the crush limit (red).
    ramp = frame[(rows.start + rows.stop) // 2, cols].astype(int)
    np.testing.assert_array_equal(ramp[0], STRAIN_ANCHORS[0])
    np.testing.assert_array_equal(ramp[-1], STRAIN_ANCHORS[-1])
    assert np.all(np.diff(ramp[:, 1]) <= 0) and ramp[0, 1] - ramp[-1, 1] > 150  # G falls
    limit = strain_limit_label(CUBE.strain_limit)
    assert limit == "15%"
    found = {text: _find(frame, text) for text in ("0%", limit, "strain", "limit",
                                                   LIFT_LABEL, "1 cm")}
    assert all(len(at) == 1 for at in found.values()), found
    ((zero_row, zero_col),), ((limit_row, limit_col),) = found["0%"], found[limit]
    # The numbers stand under the strip, "0%" at its left end, the limit at its right.
    assert zero_row == limit_row > rows.stop and zero_col == cols.start
    assert limit_col + text_size(limit)[0] == cols.stop
    assert found["strain"][0][0] > zero_row and found["strain"][0][1] == cols.start
    # "lift h" stands just above the dashed line, "1 cm" in the ground beside its bar.
    classes = pixel_classes(frame)
    dash_row = int(np.argmax(np.all(frame[:, :2] == np.array(MARK), axis=(1, 2))))
    (lift_row, _), = found[LIFT_LABEL]
    assert 0 < dash_row - (lift_row + text_size(LIFT_LABEL)[1]) <= 4
    (cm_row, cm_col), = found["1 cm"]
    assert classes[cm_row, cm_col - 1] == PIXEL_CLASSES.index("ground")


def test_the_limit_number_follows_the_object_and_nothing_else_changes() -> None:
    soft = dataclasses.replace(CUBE, strain_limit=0.075)
    base, other = _frame("particles"), _frame("particles", soft)
    assert _find(other, "7.5%") and not _find(base, "7.5%") and _find(base, "15%")
    rows, cols = _legend_strip(base)
    warm = PIXEL_CLASSES.index("object")
    # The object's own colour is its strain over the limit (it sags a little at rest);
    # beyond it, only the number at the strip's right end differs.
    body = (pixel_classes(base) == warm) & (pixel_classes(other) == warm)
    body[rows, cols] = False
    changed = np.nonzero(np.any(base != other, axis=-1) & ~body)
    assert changed[0].size and changed[0].min() > rows.stop
    assert changed[0].max() < rows.stop + 4 * text_size("0")[1]
    assert changed[1].min() >= cols.start and changed[1].max() < cols.stop


def test_larger_frames_get_wider_strokes_and_thumbnails_none() -> None:
    big = _frame("particles", width=2 * W, height=2 * H)
    assert label_scale(2 * H) == 2 and len(_find(big, LIFT_LABEL, scale=2)) == 1
    assert len(_find(big, strain_limit_label(CUBE.strain_limit), scale=2)) == 1
    thumb = _frame("particles", width=W // 4, height=H // 4)
    assert thumb.shape == (H // 4, W // 4, 3) and label_scale(H // 4) == 0
    assert not _find(thumb, "1 cm") and not _find(thumb, "0%")


def test_the_font_says_what_it_cannot_draw() -> None:
    assert text_mask("1 cm").shape == text_size("1 cm")[::-1] == (7, 23)
    assert text_mask("0%", 3).shape == (21, 33)
    with pytest.raises(ValueError, match="no glyph for"):
        text_mask("N/m")
    with pytest.raises(ValueError, match="scale"):
        text_mask("0", 0)
