"""Figure files: a PNG is written with a colour palette, smaller than matplotlib's RGBA and showing the same
curves (tests/figcheck.py); other formats are written as matplotlib writes them."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from PIL import Image

from fwctl.plotting.figure import PNG_COLOURS, save_figure


def _noisy_figure() -> Figure:
    """Four noisy curves (the kind of a turbulent run's figure: many antialiased colours in RGBA)."""
    rng = np.random.default_rng(0)
    fig = Figure(figsize=(8.0, 6.0))
    t = np.linspace(0.0, 60.0, 3000)
    for k in range(4):
        ax = fig.add_subplot(2, 2, k + 1)
        ax.plot(t, np.cumsum(rng.normal(size=t.size)), label="a")
        ax.plot(t, np.cumsum(rng.normal(size=t.size)), label="b")
        ax.set_ylabel(f"signal {k}")
    return fig


def test_png_has_a_palette_and_shows_the_lines(tmp_path):
    from figcheck import assert_png_shows_lines

    fig = _noisy_figure()
    p = save_figure(fig, tmp_path / "f.png")
    rgba = tmp_path / "rgba.png"
    fig.savefig(rgba, dpi=90)
    with Image.open(p) as im:
        assert im.mode == "P" and im.size == Image.open(rgba).size
        assert len(im.getcolors(maxcolors=PNG_COLOURS)) <= PNG_COLOURS
    assert p.stat().st_size < 0.6 * rgba.stat().st_size, (p.stat().st_size, rgba.stat().st_size)
    assert assert_png_shows_lines(fig, p) == 8


def test_other_formats_are_written_by_matplotlib(tmp_path):
    p = save_figure(_noisy_figure(), tmp_path / "f.svg")
    assert p.read_text().lstrip().startswith("<?xml")
