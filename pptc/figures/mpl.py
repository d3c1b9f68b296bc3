"""Matplotlib figures without pyplot: no global backend switch, no figure registry.

Library code must not call ``matplotlib.use`` (it changes the backend of the whole process,
a notebook's included) nor keep figures in pyplot's registry. :func:`subplots` makes a
:class:`matplotlib.figure.Figure` directly; ``Figure.savefig`` renders PNG, SVG and PDF
with the matching non-interactive canvas on its own.
"""

from __future__ import annotations

import sys
import threading

__all__ = ["subplots", "colour_cycle", "preload", "guarded"]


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


def guarded(path, draw, *args, say=None):
    """``draw(*args)`` (which writes the figure ``path`` and returns it), or None when it fails: one
    line to ``say`` (default: stderr), "pptc: max_step.png was not drawn (OverflowError: ...); the
    results stand". A figure is a by-product: whatever the data, it never loses the result written
    before it. numpy's and matplotlib's warnings about data the tool expects (overflow, NaN, a log
    axis without positive values) are kept from the terminal here, and only here.

    Parameters
    ----------
    path : path-like
        The figure's file (named in the line).
    draw : callable
    say : callable, optional
        Takes the line.
    """
    import warnings

    import numpy as np

    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            warnings.simplefilter("ignore", UserWarning)
            return draw(*args)
    except Exception as exc:  # noqa: BLE001 - a figure is a by-product: the results stand
        from pathlib import Path

        line = (f"pptc: {Path(path).name} was not drawn ({type(exc).__name__}: {' '.join(str(exc).split())[:200]}); "
                f"the results stand")
        if say is not None:
            say(line)
        else:
            print(line, file=sys.stderr)
        return None
