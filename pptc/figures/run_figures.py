"""Figures of a run, one PNG each, in the manner of the paper's Figures 3-11.

Per analysis loop (file names carry the loop label when there are several):

- ``tracking.png`` - y and y_r (Figures 3, 7);
- ``error_funnel.png`` - e1 inside its band (Figures 4, 8);
- ``states.png`` - x1..xn (Figures 5, 9);
- ``v_aleph.png`` - v and aleph against time (Figures 6, 10); with actuator limits, the applied v and the
  limit lines too, and an axis that stays within 1.5 times what the actuator applies;
- ``hysteresis_loop.png`` - aleph against v over the second half of the run (past the start-up);
- ``theta_norms.png`` - the norms of the weight estimates;
- ``errors_compared.png`` - e1 of every loop on one plot (Figure 11), with two or more loops.

Long runs are thinned to at most ``MAX_POINTS`` points per line (every k-th sample:
no averaging, so oscillations keep their amplitude).

Axes carry the unit each FMU declares for the variable (``units``; by default read from the run
folder's ``provenance.json``): ``time (s)``, ``(dimensionless)`` for unit ``1``, nothing for a
variable without one. Legends sit above the plot area, right of the title, never on the curves;
a title that would run into its legend goes above it, a y label pushed out of the figure moves in
(:func:`pptc.figures.layout.fit`). Axis labels spell ``aleph``: the Hebrew glyph rotated on a y
axis reads like a per-cent sign.

``pptc run`` draws them in child processes started at the beginning of the run
(:mod:`pptc.figures.children`), with this same :func:`write_figures` (the same bytes).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import layout
from ..results.files import save_figure

__all__ = ["write_figures", "MAX_POINTS", "FIGURES", "FORMATS", "with_unit", "legend_above", "thin", "units_of"]

MAX_POINTS = 20000
FIGURES = ("tracking", "error_funnel", "states", "v_aleph", "hysteresis_loop", "theta_norms", "errors_compared")
FORMATS = ("png", "svg", "pdf")


def with_unit(label: str, unit) -> str:
    if not unit:
        return label
    return f"{label} (dimensionless)" if unit == "1" else f"{label} ({unit})"


def legend_above(ax, ncol=None):
    """The legend above the plot area at the right (the title goes left): off the curves."""
    n = len(ax.get_legend_handles_labels()[0])
    ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=ncol or max(1, n), frameon=False,
              borderaxespad=0.2, fontsize="small", handlelength=1.6, columnspacing=1.0)


def units_of(out_dir: Path) -> dict:
    import json

    try:
        return json.loads((out_dir / "provenance.json").read_text(encoding="utf-8")).get("units", {})
    except (OSError, ValueError):
        return {}


def plant_units(units: dict, sig: dict) -> dict:
    """``units`` where the controller's e1, y_r, omega and band edges, dimensionless in a generic controller,
    take the unit of y (the plant's x1), and its v the unit of the plant's applied v: e1 is in x1's unit
    whatever the controller declares."""
    out = dict(units)
    for keys, source in ((("e1", "yr", "omega", "band_lower", "band_upper"), sig.get("y")),
                         (("v",), sig.get("v_applied"))):
        unit = units.get(source) if isinstance(source, str) else None
        if not unit or unit == "1":
            continue
        for key in keys:
            name = sig.get(key)
            if isinstance(name, str) and units.get(name) in (None, "1"):
                out[name] = unit
    return out


def thin(*arrays):
    n = len(arrays[0])
    stride = max(1, -(-n // MAX_POINTS))
    return [a[::stride] for a in arrays]


class _Page:
    """What every figure of one call of :func:`write_figures` shares: the folder, the columns, the
    units, the format, the violation mark, and the list of files written."""

    def __init__(self, out_dir: Path, columns: dict, units: dict, fmt: str, violation_time) -> None:
        self.out_dir, self.columns, self.units, self.fmt = out_dir, columns, units, fmt
        self.violation_time, self.t = violation_time, columns["time"]
        self.written: list[Path] = []
        self.headings: list[tuple] = []          # (axes, title, legend) of the figure being drawn

    def unit(self, name, label):
        return with_unit(label, self.units.get(name) if name else None)

    def col(self, name):
        return None if name is None else self.columns.get(name)

    def mark(self, ax):
        if self.violation_time is not None:
            ax.axvline(self.violation_time, color="red", lw=0.8, ls=":",
                       label=f"bound violated, t = {self.violation_time:.4g} s")

    def heading(self, ax, title, ncol=None):
        """The title at the left, the legend above the plot at the right; :meth:`save` raises the
        title over the legend if they would run into each other."""
        text = ax.set_title(title, loc="left")
        legend_above(ax, ncol)
        self.headings.append((ax, text, ax.get_legend()))

    def save(self, fig, name):
        path = self.out_dir / f"{name}.{self.fmt}"
        # fixed margins: tight_layout took a third of the figures' time and these layouts are simple;
        # layout.fit moves them only where a title meets its legend or a y label leaves the figure
        fig.subplots_adjust(left=0.13, right=0.97, top=0.91, bottom=0.12, hspace=0.12)
        layout.fit(fig, [h for h in self.headings if h[0].figure is fig])
        self.headings = [h for h in self.headings if h[0].figure is not fig]
        save_figure(fig, path, self.fmt, dpi=110)
        self.written.append(path)


def _tracking(page, sig, suffix, title, mpl):
    y, yr = page.col(sig.get("y")), page.col(sig.get("yr"))
    if y is None and yr is None:
        return
    fig, ax = mpl.subplots(figsize=(7, 3.6))
    if yr is not None:
        ax.plot(*thin(page.t, yr), "r--", lw=1.2, label="$y_r$")
    if y is not None:
        ax.plot(*thin(page.t, y), "b-", lw=0.9, label="$y$")
    page.mark(ax)
    ax.set(xlabel="time (s)", ylabel=page.unit(sig.get("y") or sig.get("yr"), "output y, reference $y_r$"))
    page.heading(ax, f"Desired trajectory and output{title}")
    page.save(fig, f"tracking{suffix}")


def _error_funnel(page, sig, suffix, title, mpl):
    e1 = page.col(sig.get("e1"))
    if e1 is None:
        return
    fig, ax = mpl.subplots(figsize=(7, 3.6))
    lo, hi = page.col(sig.get("band_lower")), page.col(sig.get("band_upper"))
    if lo is not None and hi is not None:
        ax.plot(*thin(page.t, hi), "r--", lw=1.0, label="band edges")
        ax.plot(*thin(page.t, lo), "r--", lw=1.0)
    ax.plot(*thin(page.t, e1), "b-", lw=0.7, label="$e_1$")
    page.mark(ax)
    ax.set(xlabel="time (s)", ylabel=page.unit(sig.get("e1"), "tracking error $e_1$"))
    page.heading(ax, f"Tracking error inside the prescribed band{title}")
    page.save(fig, f"error_funnel{suffix}")


def _states(page, sig, suffix, title, mpl):
    states = [page.col(s) for s in sig.get("states", [])]
    if not states or any(s is None for s in states):
        return
    fig, axes = mpl.subplots(len(states), 1, figsize=(7, 1.9 * len(states) + 0.6), sharex=True)
    axes = np.atleast_1d(axes)
    for i, (ax, s) in enumerate(zip(axes, states), start=1):
        ax.plot(*thin(page.t, s), lw=0.7)
        ax.set_ylabel(page.unit(sig["states"][i - 1], f"$x_{i}$"))
    axes[0].set_title(f"States{title}", loc="left")
    axes[-1].set_xlabel("time (s)")
    page.save(fig, f"states{suffix}")


def _v_aleph(page, sig, suffix, title, mpl, limits=None):
    v, aleph = page.col(sig.get("v")), page.col(sig.get("aleph"))
    if v is None or aleph is None:
        return
    applied = page.col(sig.get("v_applied"))
    fig, (a1, a2) = mpl.subplots(2, 1, figsize=(7, 4.6), sharex=True)
    a1.plot(*thin(page.t, aleph), "b-", lw=0.6)
    a1.set_ylabel(page.unit(sig.get("aleph"), "aleph"))
    a1.set_title(f"Hysteresis output $\\aleph$ and input $v${title}", loc="left")
    a2.plot(*thin(page.t, v), "g-", lw=0.6, label="$v$ commanded")
    if applied is not None:
        a2.plot(*thin(page.t, applied), "k-", lw=0.6, label="$v$ applied")
    for key in ("v_min", "v_max"):
        if (limits or {}).get(key) is not None:
            a2.axhline(limits[key], color="red", lw=0.7, ls="--", label=key.replace("_", " "))
    note = readable_command_axis(a2, v, applied, limits or {})
    if note:
        a2.text(0.01, 0.03, note, transform=a2.transAxes, fontsize=7, color="0.3")
    if applied is not None or limits:
        a2.legend(fontsize=7, loc="upper right")
    # the plant's unit of v where it has one (the controller's v is dimensionless unless built for the plant)
    unit = page.units.get(sig.get("v_applied")) or page.units.get(sig.get("v"))
    a2.set(ylabel=with_unit("$v$", unit), xlabel="time (s)")
    page.save(fig, f"v_aleph{suffix}")


COMMAND_AXIS_FACTOR = 1.5
"""The command's axis spans at most this factor times the applied range (the limits, or else the
99th percentile of |v|): a diverging command stays readable."""


def readable_command_axis(ax, v, applied, limits) -> str:
    """Limit the v axis to what the actuator can apply (the limits, or the applied v) or, without
    them, to the bulk of the command; returns a note naming what lies beyond it ("" when nothing)."""
    import numpy as np

    v = np.asarray(v, dtype=float)
    finite = v[np.isfinite(v)]
    if finite.size == 0:
        return "v is not finite at any recorded point"
    bounds = [abs(limits[k]) for k in ("v_min", "v_max") if limits.get(k) is not None]
    if applied is not None:
        a = np.asarray(applied, dtype=float)
        a = a[np.isfinite(a)]
        bounds += [float(np.max(np.abs(a)))] if a.size else []
    span = max(bounds) if bounds else float(np.percentile(np.abs(finite), 99))
    if not span > 0:
        return ""
    top = COMMAND_AXIS_FACTOR * span
    peak = float(np.max(np.abs(finite)))
    if peak <= top and finite.size == v.size:
        return ""
    ax.set_ylim(-top, top)
    outside = int(np.count_nonzero(~np.isfinite(v) | (np.abs(np.nan_to_num(v)) > top)))
    return f"v commanded beyond the axis at {outside} of {v.size} points (max |v| {peak:.3g})"


def _hysteresis_loop(page, sig, suffix, title, mpl):
    v, aleph, t = page.col(sig.get("v")), page.col(sig.get("aleph")), page.t
    if v is None or aleph is None:
        return
    half = t >= t[0] + 0.5 * (t[-1] - t[0])     # the steady oscillation, past the start-up transient
    fig, ax = mpl.subplots(figsize=(5.2, 4.4))
    ax.plot(*thin(v[half], aleph[half]), "b-", lw=0.4)
    ax.set(xlabel=page.unit(sig.get("v"), "input $v$"), ylabel=page.unit(sig.get("aleph"), "output aleph"))
    ax.set_title(f"Hysteresis loop, t >= {t[half][0]:.3g} s{title}", loc="left")
    page.save(fig, f"hysteresis_loop{suffix}")


def _theta_norms(page, sig, suffix, title, mpl):
    norms = [page.col(s) for s in sig.get("theta_norms", [])]
    if not norms or any(s is None for s in norms):
        return
    fig, ax = mpl.subplots(figsize=(7, 3.6))
    for i, s in enumerate(norms, start=1):
        ax.plot(*thin(page.t, s), lw=0.9, label=f"$\\|\\hat\\theta_{i}\\|$")
    ax.set(xlabel="time (s)", ylabel=page.unit(sig["theta_norms"][0], "norm"))
    page.heading(ax, f"Weight estimates{title}")
    page.save(fig, f"theta_norms{suffix}")


def _errors_compared(page, analysis, mpl):
    loops = [(a.label, page.col(a.signals.get("e1")), page.col(a.signals.get("band_lower")),
              page.col(a.signals.get("band_upper"))) for a in analysis]
    loops = [lp for lp in loops if lp[1] is not None]
    if len(loops) < 2:
        return
    fig, ax = mpl.subplots(figsize=(7, 3.6))
    for label, e1, _, _ in loops:
        ax.plot(*thin(page.t, e1), lw=0.8, label=f"$e_1$, {label}")
    lo, hi = loops[0][2], loops[0][3]
    if lo is not None and hi is not None:
        ax.plot(*thin(page.t, hi), "k--", lw=0.8, label="band edges")
        ax.plot(*thin(page.t, lo), "k--", lw=0.8)
    ax.set(xlabel="time (s)", ylabel=page.unit(analysis[0].signals.get("e1"), "tracking error $e_1$"))
    page.heading(ax, "Tracking errors compared", ncol=2)
    page.save(fig, "errors_compared")


_PER_LOOP = (("tracking", _tracking), ("error_funnel", _error_funnel), ("states", _states), ("v_aleph", _v_aleph),
             ("hysteresis_loop", _hysteresis_loop), ("theta_norms", _theta_norms))
"""The figures of one loop, in the order they are drawn (:data:`FIGURES` without errors_compared)."""


def write_figures(out_dir: Path, columns: dict, analysis, violation_time=None, units=None, fmt="png",
                  only=None) -> list[Path]:
    """Write the figures; ``columns`` maps ``time`` and ``instance.variable`` to arrays.

    ``units``: ``{"instance.variable": unit}`` (default: the run folder's provenance.json);
    ``fmt``: png, svg or pdf; ``only``: names from :data:`FIGURES` to draw (default all)."""
    from . import mpl

    out_dir = Path(out_dir)
    units = units_of(out_dir) if units is None else units
    for loop in analysis:
        units = plant_units(units, loop.signals)
    page = _Page(out_dir, columns, units, fmt, violation_time)
    wanted = set(FIGURES if only is None else only)
    many = len(analysis) > 1
    for loop in analysis:
        suffix, title = (f"_{loop.label}", f" ({loop.label})") if many else ("", "")
        for name, draw in _PER_LOOP:
            if name == "v_aleph" and name in wanted:
                _v_aleph(page, loop.signals, suffix, title, mpl, getattr(loop, "limits", None))
            elif name in wanted:
                draw(page, loop.signals, suffix, title, mpl)
    if many and "errors_compared" in wanted:
        _errors_compared(page, analysis, mpl)
    return page.written
