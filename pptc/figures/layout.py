"""Margins that fit what a figure holds (a title raised over a legend it would run into, a y label
moved in from the left edge), and the axis helpers that let any data be drawn (:func:`drawable`,
:func:`choose_scale`, :func:`note`).

The run figures keep fixed margins (``tight_layout`` took a third of their time). :func:`fit`
measures only what can collide - the title against the legend beside it (a violated run's legend
holds one entry more, "bound violated, t = ..."), the y axis' labels against the figure's left
edge (wide tick labels, such as -1000) - and changes nothing when nothing collides, so that a
figure whose parts fit is drawn as before, to the byte.
"""

from __future__ import annotations

__all__ = ["fit", "GAP_PX", "CEILING", "drawable", "choose_scale", "note", "limits_note"]

GAP_PX = 4.0
"""Pixels kept between a title and a legend, and between a y label and the figure's edge (at the
figure's own dpi)."""


def _renderer(fig):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    return canvas.get_renderer()


def _collide(a, b) -> bool:
    """Whether two boxes (display pixels) overlap or come closer than :data:`GAP_PX` side by side."""
    return a.x0 < b.x1 + GAP_PX and b.x0 < a.x1 + GAP_PX and a.y0 < b.y1 and b.y0 < a.y1


def _raise_titles(fig, headings, renderer) -> float:
    """Raise each title that runs into its legend above it; the pixels the highest one then lacks
    below the figure's top edge (0 when all fit)."""
    from matplotlib import rcParams

    lacking = 0.0
    for ax, title, legend in headings:
        box, lbox = title.get_window_extent(renderer), legend.get_window_extent(renderer)
        if not _collide(box, lbox):
            continue
        raised = (lbox.y1 - box.y0 + GAP_PX) * 72.0 / fig.dpi               # points, as set_title takes
        title = ax.set_title(title.get_text(), loc="left", pad=rcParams["axes.titlepad"] + raised)
        lacking = max(lacking, title.get_window_extent(renderer).y1 + GAP_PX - fig.bbox.height)
    return lacking


def _y_labels_lacking(fig, renderer) -> float:
    """The pixels the widest y axis (tick labels and label) lacks at the figure's left edge."""
    lacking = 0.0
    for ax in fig.axes:
        box = ax.yaxis.get_tightbbox(renderer)
        if box is not None:
            lacking = max(lacking, GAP_PX - box.x0)
    return lacking


def fit(fig, headings=()) -> None:
    """Move the figure's top and left margins where its title or its y labels would not fit.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        With its margins set (``subplots_adjust``).
    headings : iterable of (axes, title, legend)
        A title (the :class:`~matplotlib.text.Text` ``set_title`` returned, left-aligned) and the
        legend placed above the same axes, at the right.
    """
    renderer = _renderer(fig)
    params = fig.subplotpars
    top = _raise_titles(fig, list(headings), renderer)
    if top > 0:
        fig.subplots_adjust(top=params.top - top / fig.bbox.height)
    left = _y_labels_lacking(fig, renderer)
    if left > 0:
        fig.subplots_adjust(left=params.left + left / fig.bbox.width)


CEILING = 1e100
"""The largest magnitude drawn as it is: beyond it matplotlib's tick and limit arithmetic overflows
(a log axis up to 1.8e289 asks for ticks past the largest double); such values are drawn at the
ceiling, and the figure says how many."""


def drawable(values, ceiling: float = CEILING):
    """``(array, clipped, not_finite)``: ``values`` as floats with NaN and infinities as NaN (not
    drawn) and magnitudes above ``ceiling`` set to it (sign kept); the counts of each."""
    import numpy as np

    with np.errstate(all="ignore"):
        x = np.array([v if isinstance(v, (int, float)) and not isinstance(v, bool) else np.nan for v in values]
                     if not isinstance(values, np.ndarray) else values, dtype=float)
        bad = ~np.isfinite(x)
        x[bad] = np.nan
        over = np.abs(x) > ceiling
        x[over] = np.sign(x[over]) * ceiling
    return x, int(over.sum()), int(bad.sum())


def choose_scale(values, spread: float = 50.0) -> str:
    """``"log"`` for positive values spanning more than ``spread`` (a factor), ``"symlog"`` for
    values of both signs spanning more than that, ``"linear"`` else (constant data, one value, none)."""
    import numpy as np

    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < 2 or np.ptp(x) == 0:
        return "linear"
    big, small = float(np.max(np.abs(x))), float(np.min(np.abs(x[x != 0]))) if (x != 0).any() else 0.0
    if (x > 0).all():
        return "log" if big > spread * small else "linear"
    return "symlog" if small > 0 and big > spread * small and (x < 0).any() and (x > 0).any() else "linear"


def limits_note(clipped: int, not_finite: int, ceiling: float = CEILING) -> str:
    """The words a figure carries for what it could not draw as it is ('' when nothing)."""
    parts = []
    if clipped:
        parts.append(f"{clipped} value{'s' if clipped > 1 else ''} beyond {ceiling:.0e} drawn at it")
    if not_finite:
        parts.append(f"{not_finite} not finite, not drawn")
    return "; ".join(parts)


def note(ax, text: str) -> None:
    """A small grey note in the axes' lower right corner (nothing for an empty text)."""
    if text:
        ax.text(0.99, 0.03, text, transform=ax.transAxes, ha="right", va="bottom", fontsize="x-small", color="0.35")
