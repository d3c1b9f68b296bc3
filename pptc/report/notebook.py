"""What a result shows in Jupyter (``_repr_html_``): its status, key metrics and its main plot.

The plot is a small PNG drawn with matplotlib's object API (a ``Figure`` and the Agg canvas, no
pyplot: nothing of the process's matplotlib state changes), inlined, so that the notebook file
holds it and shows it anywhere, with no script to trust.
"""

from __future__ import annotations

import base64
import io
import math

import numpy as np

from .page import esc, table
from .thin import peak_indices

__all__ = ["figure_html", "card", "line_png"]


def line_png(x, series: dict, x_label: str, y_label: str, title: str, log_x: bool = False, log_y: bool = False,
             points=False) -> str:
    """A small PNG of ``series`` (``{label: y}``) against ``x``, as an ``<img>`` with a data URL.

    ``points``: True to draw every series as points, or the labels of those drawn so (the others are
    lines; a label starting with ``band`` is a red dashed line)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    x = np.asarray(x, dtype=float)
    fig = Figure(figsize=(6.4, 2.6), dpi=80)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    keep = peak_indices([np.asarray(y, dtype=float) for y in series.values()], len(x), 400)
    for label, y in series.items():
        y = np.asarray(y, dtype=float)
        if points is True or (not isinstance(points, bool) and label in points):
            ax.plot(x[keep], y[keep], "o", ms=3, label=label)
        elif label.startswith("band"):
            ax.plot(x[keep], y[keep], "r--", lw=0.9, label=label)
        else:
            ax.plot(x[keep], y[keep], lw=0.9, label=label)
    if log_x:
        ax.set_xscale("log")
    if log_y:
        ax.set_yscale("log")
    ax.set(xlabel=x_label, ylabel=y_label)
    ax.set_title(title, loc="left", fontsize="medium")
    if len(series) > 1:
        ax.legend(fontsize="small", frameon=False)
    fig.subplots_adjust(left=0.15, right=0.98, top=0.88, bottom=0.2)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    data = base64.b64encode(buffer.getvalue()).decode("ascii")
    return f'<img alt="{esc(title)}" src="data:image/png;base64,{data}">'


def figure_html(make) -> str:
    """``make()`` (a plot's HTML), or a note when it cannot be drawn: a result always shows itself."""
    try:
        return make()
    except (ValueError, TypeError, KeyError, IndexError, ImportError) as exc:
        return f'<p style="color:#777">(no plot: {esc(exc)})</p>'


def card(title: str, sentence: str, kind: str, metrics: list, plot: str, where=None) -> str:
    """The whole fragment: a heading, the status sentence, a table of key metrics, the plot."""
    color = {"ok": "#2e7d32", "bad": "#c62828"}.get(kind, "#ef6c00")
    rows = [[k, v] for k, v in metrics if v is not None and not (isinstance(v, float) and math.isnan(v))]
    folder = f'<div style="color:#777">{esc(where)}</div>' if where is not None else ""
    return (f'<div><b>{esc(title)}</b>{folder}<div style="border-left:4px solid {color};padding:2px 8px;'
            f'margin:4px 0">{esc(sentence)}</div>{table(["", ""], rows) if rows else ""}{plot}</div>')
