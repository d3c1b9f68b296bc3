"""Matplotlib figures without pyplot: no global backend switch, no figure registry.

Library code must not call ``matplotlib.use`` (it changes the backend of the whole process,
a notebook's included) nor keep figures in pyplot's registry. :func:`subplots` makes a
:class:`matplotlib.figure.Figure` directly; ``Figure.savefig`` renders PNG, SVG and PDF
with the matching non-interactive canvas on its own.
"""

from __future__ import annotations

__all__ = ["subplots", "colour_cycle"]


def subplots(nrows: int = 1, ncols: int = 1, figsize=None, **kwargs):
    """``(figure, axes)`` like ``pyplot.subplots``, but the figure belongs to no backend or registry."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def colour_cycle() -> list:
    """The default line colours (``axes.prop_cycle``)."""
    import matplotlib

    return matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
