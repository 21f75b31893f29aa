"""Figures without pyplot: a :class:`matplotlib.figure.Figure` made on demand, written to a file.

Every plotting function of :mod:`fwctl.plotting` draws into the figure (or axes) its caller passes, or into a new
:class:`~matplotlib.figure.Figure` made here, and returns the figure. No pyplot state is touched and no backend
is selected: :meth:`Figure.savefig <matplotlib.figure.Figure.savefig>` picks the file format's own canvas (Agg
for PNG), so importing or calling these functions never changes the backend of a notebook or a GUI session.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.axes import Axes
from matplotlib.figure import Figure

__all__ = ["PNG_COLOURS", "axes_or_new", "figure_or_new", "save_figure", "use_file_backend"]


def figure_or_new(fig: Figure | None, figsize: tuple[float, float]) -> Figure:
    """``fig`` if given (the caller's, drawn into as it is), else a new figure of ``figsize`` [in]."""
    if fig is None:
        return Figure(figsize=figsize)
    if not isinstance(fig, Figure):
        raise TypeError(f"fig must be a matplotlib Figure, got {type(fig).__name__}")
    return fig


def axes_or_new(ax: Axes | None, figsize: tuple[float, float], **subplot: object) -> tuple[Figure, Axes]:
    """``(ax.figure, ax)`` if ``ax`` is given, else a new figure of ``figsize`` [in] with one axes (``subplot``
    keywords passed to :meth:`~matplotlib.figure.Figure.add_subplot`, e.g. ``projection="polar"``)."""
    if ax is None:
        fig = Figure(figsize=figsize)
        return fig, fig.add_subplot(**subplot)
    if not isinstance(ax, Axes):
        raise TypeError(f"ax must be matplotlib Axes, got {type(ax).__name__}")
    return ax.figure, ax


#: Colours of a written PNG's palette (:func:`save_figure`).
PNG_COLOURS = 128


def save_figure(fig: Figure, path: str | Path, *, dpi: int = 90, tight: bool = False) -> Path:
    """Write ``fig`` to ``path`` (parent folders made; ``tight``: ``tight_layout`` first); returns the path.

    A ``.png`` is written with a palette of :data:`PNG_COLOURS` colours (Pillow's median cut, no dithering)
    instead of 32-bit RGBA: a line plot has far fewer colours than that (its lines, their antialiased edges and
    the text), and the file is ~3x smaller with no visible change (the 59 figures of the main job, measured:
    ~11 MB in RGBA, 3.9 MB with 256 colours, 3.5 MB with 128, 3.2 MB with 64). Other formats are written as
    matplotlib writes them.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if tight:
        fig.tight_layout()
    if path.suffix.lower() != ".png":
        fig.savefig(path, dpi=dpi)
        return path
    import io

    from PIL import Image

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    with Image.open(buf) as im:
        rgb = im.convert("RGB")
    pal = rgb.quantize(colors=PNG_COLOURS, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    pal.save(path, format="PNG", optimize=True)
    return path


def use_file_backend() -> None:
    """Select matplotlib's Agg backend (files only, never a window), for a command-line run that writes figures.

    fwctl's own figures do not need it (:class:`~matplotlib.figure.Figure` objects render through their file
    format's canvas); it keeps pyplot code of a user's plug-in (e.g. a controller factory) from opening windows
    or failing without a display. Called by the CLI before it writes figures; never at import.
    """
    import matplotlib

    matplotlib.use("Agg")
