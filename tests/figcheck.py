"""Checks that a written figure shows what its :class:`matplotlib.figure.Figure` holds, by the pixels of the file.

:func:`drawn_fraction` maps every point of a plotted line to its pixel in the PNG written from the figure (figure
fractions, so any ``dpi``; the figure saved without a tight bounding box, as :func:`fwctl.plotting.figure.save_figure`
does) and counts the points whose neighbourhood holds the line's colour: a file that is blank, shows other data,
or was written from another figure fails, where its size or existence would not.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.image import imread


def solid_lines(fig: Figure):
    """(axes, line) of every visible solid data line with finite points inside its axes."""
    for ax in fig.axes:
        for ln in ax.get_lines():
            if ln.get_visible() and ln.get_linestyle() in ("-", "solid") and len(ln.get_xydata()) > 1:
                yield ax, ln


def _pixels(fig: Figure, ax, line, W: int, H: int, max_points: int | None) -> np.ndarray:
    """(column, row) pixel positions of ``line``'s finite points inside ``ax`` (up to ``max_points``, evenly)."""
    xy = np.asarray(line.get_xydata(), dtype=float)
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if max_points is not None and len(xy) > max_points:
        xy = xy[np.linspace(0, len(xy) - 1, max_points).astype(int)]
    frac = (ax.transData + fig.transFigure.inverted()).transform(xy) if len(xy) else np.zeros((0, 2))
    box = ax.get_position()
    frac = frac[(frac[:, 0] > box.x0) & (frac[:, 0] < box.x1) & (frac[:, 1] > box.y0) & (frac[:, 1] < box.y1)]
    legend = ax.get_legend()
    if legend is not None and len(frac):  # a legend box hides what is under it
        lb = legend.get_window_extent().transformed(fig.transFigure.inverted())
        frac = frac[~((frac[:, 0] > lb.x0) & (frac[:, 0] < lb.x1) & (frac[:, 1] > lb.y0) & (frac[:, 1] < lb.y1))]
    return np.column_stack([frac[:, 0] * W - 0.5, (1.0 - frac[:, 1]) * H - 0.5])


def _has(patch: np.ndarray, colour: np.ndarray) -> bool:
    """Whether a pixel of ``patch`` is ``colour`` or, for a thin antialiased line, ``colour`` blended over the white
    background with a coverage of at least 35 % (within 0.08 per RGB channel)."""
    px = patch.reshape(-1, 3)
    if np.any(np.all(np.abs(px - colour) < 0.12, axis=1)):
        return True
    d = 1.0 - colour
    if float(d @ d) < 1e-6:  # a white line: nothing to blend
        return False
    a = ((1.0 - px) @ d) / float(d @ d)
    blend = 1.0 - a[:, None] * d
    return bool(np.any((a >= 0.35) & np.all(np.abs(px - blend) < 0.08, axis=1)))


def drawn_fraction(fig: Figure, png: str | Path, ax, line, *, tol_px: int = 2, max_points: int = 300) -> float:
    """Share of ``line``'s points (up to ``max_points``, evenly picked, those inside the axes) whose pixel
    neighbourhood (+- ``tol_px``) in ``png`` holds the line's colour (within 0.12 per RGB channel), or where a line
    drawn after it on the same axes passes (within ``tol_px``) and its colour is seen instead (a curve hidden
    under another one, e.g. a prediction that equals the flight); points under the axes' legend are left out."""
    img = imread(str(png))[..., :3]
    H, W = img.shape[:2]
    pts = _pixels(fig, ax, line, W, H, max_points)
    if not len(pts):
        return 0.0
    lines = ax.get_lines()
    later = [(np.array(to_rgb(ln.get_color())), _pixels(fig, ax, ln, W, H, None))
             for ln in lines[lines.index(line) + 1 :] if ln.get_visible()]  # fmt: skip
    colour = np.array(to_rgb(line.get_color()))
    hits = 0
    for x, y in pts:
        c, r = int(round(x)), int(round(y))
        patch = img[max(r - tol_px, 0) : r + tol_px + 1, max(c - tol_px, 0) : c + tol_px + 1]
        if _has(patch, colour):
            hits += 1
            continue
        for col, q in later:
            if len(q) and np.min(np.hypot(q[:, 0] - x, q[:, 1] - y)) <= tol_px + 1 and _has(patch, col):
                hits += 1
                break
    return hits / len(pts)


def assert_png_shows_lines(fig: Figure, png: str | Path, *, min_fraction: float = 0.9, min_lines: int = 1) -> int:
    """Every solid line of ``fig`` is seen in ``png`` at ``min_fraction`` of its points; returns the lines checked.

    Raises
    ------
    AssertionError
        Naming the axes (its y label) and the line whose points are missing, or with fewer than ``min_lines``.
    """
    n = 0
    for ax, ln in solid_lines(fig):
        f = drawn_fraction(fig, png, ax, ln)
        assert f >= min_fraction, f"{Path(png).name}: line {ln.get_label()!r} of axes {ax.get_ylabel()!r}: {f:.0%}"
        n += 1
    assert n >= min_lines, f"{Path(png).name}: {n} solid lines, expected >= {min_lines}"
    return n
