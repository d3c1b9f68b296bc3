"""The interactive plots of a report (Bokeh): lines over time, points over a parameter.

Every plot has pan, box and wheel zoom, reset and a hover that shows the values under the cursor;
the time plots of one report share their time axis (zooming one zooms all). Long runs are thinned
by :func:`pptc.report.thin.peak_indices` (each interval's min and max).
"""

from __future__ import annotations

import numpy as np

from .thin import peak_indices

__all__ = ["time_plot", "scatter_plot", "Line", "COLORS"]

COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#17becf")
TOOLS = "pan,box_zoom,wheel_zoom,reset,save"


class Line:
    """One line of a plot: a label, its values, and how it is drawn (``dash``: 'solid', 'dashed' ...)."""

    def __init__(self, label: str, y, color: str | None = None, dash: str = "solid", width: float = 1.3) -> None:
        self.label, self.y, self.color, self.dash, self.width = label, np.asarray(y, dtype=float), color, dash, width


def _figure(title: str, x_label: str, y_label: str, x_range=None, x_log: bool = False, height: int = 300,
            y_log: bool = False):
    from bokeh.plotting import figure

    options = {"x_range": x_range} if x_range is not None else {}
    fig = figure(title=title, height=height, sizing_mode="stretch_width", tools=TOOLS, active_scroll="wheel_zoom",
                 x_axis_label=x_label, y_axis_label=y_label, x_axis_type="log" if x_log else "linear",
                 y_axis_type="log" if y_log else "linear", **options)
    fig.toolbar.logo = None
    return fig


def time_plot(title: str, t, lines, y_label: str, x_range=None, marks=(), levels=()):
    """Lines over time, thinned to each interval's min and max.

    Parameters
    ----------
    title, y_label : str
    t : numpy.ndarray
        The time of every row.
    lines : list of Line
        Drawn in order; the hover shows each line's value at the time under the cursor.
    x_range : bokeh Range, optional
        Shared with the other time plots of the report.
    marks : list of (time, label)
        Vertical dotted lines (a bound violation).
    levels : list of (value, label)
        Horizontal dashed lines (an actuator limit).
    """
    from bokeh.models import ColumnDataSource, HoverTool

    t = np.asarray(t, dtype=float)
    keep = peak_indices([line.y for line in lines], len(t))
    data = {"t": t[keep], **{f"y{i}": line.y[keep] for i, line in enumerate(lines)}}
    source = ColumnDataSource(data)
    fig = _figure(title, "time (s)", y_label, x_range)
    drawn = [fig.line("t", f"y{i}", source=source, legend_label=line.label, line_width=line.width,
                      color=line.color or COLORS[i % len(COLORS)], line_dash=line.dash) for i, line in enumerate(lines)]
    ends = [float(t[0]), float(t[-1])]
    for value, label in levels:
        fig.line(ends, [float(value)] * 2, legend_label=label, color="#555", line_dash="dashed", line_width=1.2)
    finite = np.concatenate([line.y[np.isfinite(line.y)] for line in lines] + [np.zeros(1)])
    for when, label in marks:
        fig.line([float(when)] * 2, [float(finite.min()), float(finite.max())], color="red", line_dash="dotted",
                 line_width=1.5, legend_label=label)
    tips = [("t", "@t{0.000000}")] + [(line.label, f"@y{i}{{0.000000}}") for i, line in enumerate(lines)]
    fig.add_tools(HoverTool(renderers=drawn[:1], tooltips=tips, mode="vline"))
    fig.legend.location = "top_right"
    fig.legend.click_policy = "hide"
    return fig


def scatter_plot(title: str, x, ys, x_label: str, y_label: str, labels=None, x_log: bool = False,
                 names=None, lines: bool = False, y_log: bool = False):
    """Points (and, with ``lines``, lines through them) of one or more series against ``x``.

    ``ys``: ``{label: values}``; ``names``: a text per point shown by the hover (its id)."""
    from bokeh.models import ColumnDataSource, HoverTool

    x = np.asarray(x, dtype=float)
    data = {"x": x, "name": list(names) if names is not None else [""] * len(x)}
    data.update({f"y{i}": np.asarray(v, dtype=float) for i, v in enumerate(ys.values())})
    source = ColumnDataSource(data)
    fig = _figure(title, x_label, y_label, x_log=x_log, y_log=y_log)
    renderers = []
    for i, label in enumerate(ys):
        color = COLORS[i % len(COLORS)]
        if lines:
            fig.line("x", f"y{i}", source=source, color=color, legend_label=label)
        renderers.append(fig.scatter("x", f"y{i}", source=source, size=9, color=color, legend_label=label))
    tips = [("", "@name"), (x_label, "@x{0.0000g}")] + [(label, f"@y{i}{{0.0000g}}") for i, label in enumerate(ys)]
    fig.add_tools(HoverTool(renderers=renderers, tooltips=tips))
    fig.legend.location = "top_left"
    fig.legend.click_policy = "hide"
    return fig
