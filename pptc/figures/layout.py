"""Margins that fit what a figure holds: a title raised over a legend it would run into, a y label
moved in from the left edge.

The run figures keep fixed margins (``tight_layout`` took a third of their time). :func:`fit`
measures only what can collide - the title against the legend beside it (a violated run's legend
holds one entry more, "bound violated, t = ..."), the y axis' labels against the figure's left
edge (wide tick labels, such as -1000) - and changes nothing when nothing collides, so that a
figure whose parts fit is drawn as before, to the byte.
"""

from __future__ import annotations

__all__ = ["fit", "GAP_PX"]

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
