"""Matplotlib figures without pyplot: no global backend switch, no figure registry.

Library code must not call ``matplotlib.use`` (it changes the backend of the whole process,
a notebook's included) nor keep figures in pyplot's registry. :func:`subplots` makes a
:class:`matplotlib.figure.Figure` directly; ``Figure.savefig`` renders PNG, SVG and PDF
with the matching non-interactive canvas on its own.
"""

from __future__ import annotations

import threading

__all__ = ["subplots", "colour_cycle", "preload"]


def preload() -> threading.Thread:
    """Import matplotlib's figure and Agg canvas in a background thread (a third of a second).

    For a process that waits on others (a study's parent, waiting on its workers) and draws at
    the end: the import is done by then. A later import of the same modules waits for the thread
    (the import system's module locks), so an early end is safe."""
    def load():
        import matplotlib.backends.backend_agg  # noqa: F401
        import matplotlib.figure  # noqa: F401

    thread = threading.Thread(target=load, name="pptc-import-matplotlib", daemon=True)
    thread.start()
    return thread


def subplots(nrows: int = 1, ncols: int = 1, figsize=None, **kwargs):
    """``(figure, axes)`` like ``pyplot.subplots``, but the figure belongs to no backend or registry."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def colour_cycle() -> list:
    """The default line colours (``axes.prop_cycle``)."""
    import matplotlib

    return matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
