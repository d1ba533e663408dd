"""Text drawn into a rendered frame with NumPy alone: a 5 x 7 bitmap font of the few
characters the frame's labels use (``envs/physics/render.py``: the strain bar's numbers,
"strain", "limit", "lift h", "1 cm").

Monospaced, one pixel between characters; :func:`label_scale` picks the stroke width from
the frame's height so a label is as legible in a large frame as in the default 320 x 240.
"""

from __future__ import annotations

import numpy as np

GLYPH_W, GLYPH_H = 5, 7
"""One character's cell, in pixels at scale 1 (a column of spacing follows it)."""
_SPACING = 1
_BASE_HEIGHT_PX = 240
"""Frames up to this tall (the default 320 x 240) get one-pixel strokes; each further
multiple of it widens the strokes by one."""
_MIN_HEIGHT_IN_GLYPHS = 12
"""A frame fewer glyphs tall than this (a thumbnail: a test's 80 x 60 video) gets no text:
the labels would cover the scene they name."""

# Each glyph: its 7 rows, top first, "#" on and "." off.
_FONT_ROWS = {
    "0": ".###. #...# #..## #.#.# ##..# #...# .###.",
    "1": "..#.. .##.. ..#.. ..#.. ..#.. ..#.. .###.",
    "2": ".###. #...# ....# ...#. ..#.. .#... #####",
    "3": "####. ....# ....# .###. ....# ....# ####.",
    "4": "...#. ..##. .#.#. #..#. ##### ...#. ...#.",
    "5": "##### #.... ####. ....# ....# #...# .###.",
    "6": "..##. .#... #.... ####. #...# #...# .###.",
    "7": "##### ....# ...#. ..#.. .#... .#... .#...",
    "8": ".###. #...# #...# .###. #...# #...# .###.",
    "9": ".###. #...# #...# .#### ....# ...#. .##..",
    "%": "##... ##..# ...#. ..#.. .#... #..## ...##",
    ".": "..... ..... ..... ..... ..... .##.. .##..",
    " ": "..... ..... ..... ..... ..... ..... .....",
    "a": "..... ..... .###. ....# .#### #...# .####",
    "c": "..... ..... .###. #.... #.... #...# .###.",
    "f": "..##. .#..# .#... ###.. .#... .#... .#...",
    "h": "#.... #.... #.##. ##..# #...# #...# #...#",
    "i": "..#.. ..... .##.. ..#.. ..#.. ..#.. .###.",
    "l": ".##.. ..#.. ..#.. ..#.. ..#.. ..#.. .###.",
    "m": "..... ..... ##.#. #.#.# #.#.# #...# #...#",
    "n": "..... ..... #.##. ##..# #...# #...# #...#",
    "r": "..... ..... #.##. ##..# #.... #.... #....",
    "s": "..... ..... .###. #.... .###. ....# ####.",
    "t": ".#... .#... ###.. .#... .#... .#..# ..##.",
}
_GLYPHS = {ch: np.array([[c == "#" for c in row] for row in rows.split()], dtype=bool)
           for ch, rows in _FONT_ROWS.items()}


def label_scale(height: int) -> int:
    """Stroke width in pixels for text in a frame ``height`` pixels tall; 0: no text."""
    if height < _MIN_HEIGHT_IN_GLYPHS * GLYPH_H:
        return 0
    return max(1, height // _BASE_HEIGHT_PX)


def text_size(text: str, scale: int = 1) -> tuple[int, int]:
    """(width, height) in pixels of ``text`` drawn at ``scale``."""
    return scale * max(len(text) * (GLYPH_W + _SPACING) - _SPACING, 0), scale * GLYPH_H


def text_mask(text: str, scale: int = 1) -> np.ndarray:
    """(height, width) bool mask of ``text``'s pixels at ``scale``."""
    missing = sorted(set(text) - set(_GLYPHS))
    if missing:
        raise ValueError(f"no glyph for {missing} in {text!r}: the font has only"
                         f" {''.join(sorted(_GLYPHS))!r}; add the glyph to _FONT_ROWS")
    if not isinstance(scale, int | np.integer) or scale < 1:
        raise ValueError(f"scale={scale!r} must be a positive integer of pixels per stroke")
    gap = np.zeros((GLYPH_H, _SPACING), dtype=bool)
    cells = [part for ch in text for part in (_GLYPHS[ch], gap)][:-1]
    mask = np.hstack(cells) if cells else np.zeros((GLYPH_H, 0), dtype=bool)
    return np.kron(mask, np.ones((scale, scale), dtype=bool))


def draw_text(frame: np.ndarray, text: str, col: int, row: int,
              colour: tuple[int, int, int], scale: int = 1,
              halo: tuple[int, int, int] | None = None) -> None:
    """In place: ``text`` in ``colour`` with its top left corner at (``row``, ``col``); only
    the strokes are painted (the scene shows between them) and what lies outside the frame
    is cut off. ``halo``: a ``scale``-wide outline in that colour round the strokes, so a
    label stays legible where a palm or the object stands behind it."""
    mask = text_mask(text, scale)
    if halo is not None:
        k = scale
        pad = np.pad(mask, k)
        ring = np.zeros_like(pad)
        for dr in range(-k, k + 1):
            for dc in range(-k, k + 1):
                ring |= np.roll(pad, (dr, dc), axis=(0, 1))
        _paint(frame, ring & ~pad, row - k, col - k, halo)
    _paint(frame, mask, row, col, colour)


def _paint(frame: np.ndarray, mask: np.ndarray, row: int, col: int,
           colour: tuple[int, int, int]) -> None:
    """``frame`` := ``colour`` where ``mask``, placed at (``row``, ``col``), is on; clipped."""
    height, width = frame.shape[:2]
    r0, c0 = max(row, 0), max(col, 0)
    r1, c1 = min(row + mask.shape[0], height), min(col + mask.shape[1], width)
    if r0 >= r1 or c0 >= c1:
        return
    frame[r0:r1, c0:c1][mask[r0 - row:r1 - row, c0 - col:c1 - col]] = colour
