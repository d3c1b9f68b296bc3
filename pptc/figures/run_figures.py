"""Figures of a run, one PNG each, in the manner of the paper's Figures 3-11.

Per analysis loop (file names carry the loop label when there are several):

- ``tracking.png`` - y and y_r (Figures 3, 7);
- ``error_funnel.png`` - e1 inside its band (Figures 4, 8);
- ``states.png`` - x1..xn (Figures 5, 9);
- ``v_aleph.png`` - v and aleph against time (Figures 6, 10);
- ``hysteresis_loop.png`` - aleph against v over the second half of the run (past the start-up);
- ``theta_norms.png`` - the norms of the weight estimates;
- ``errors_compared.png`` - e1 of every loop on one plot (Figure 11), with two or more loops.

Long runs are thinned to at most ``MAX_POINTS`` points per line (every k-th sample:
no averaging, so oscillations keep their amplitude).

Axes carry the unit each FMU declares for the variable (``units``; by default read from the run
folder's ``provenance.json``): ``time (s)``, and ``(dimensionless)`` for unit ``1``. Legends sit
above the plot area, right of the title, never on the curves. Axis labels spell ``aleph``: the
Hebrew glyph rotated on a y axis reads like a per-cent sign.

``pptc run`` draws them in child processes started at the beginning of the run
(:mod:`pptc.figures.children`), with this same :func:`write_figures` (the same bytes).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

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


def thin(*arrays):
    n = len(arrays[0])
    stride = max(1, -(-n // MAX_POINTS))
    return [a[::stride] for a in arrays]


def write_figures(out_dir: Path, columns: dict, analysis, violation_time=None, units=None, fmt="png",
                  only=None) -> list[Path]:
    """Write the figures; ``columns`` maps ``time`` and ``instance.variable`` to arrays.

    ``units``: ``{"instance.variable": unit}`` (default: the run folder's provenance.json);
    ``fmt``: png, svg or pdf; ``only``: names from :data:`FIGURES` to draw (default all)."""
    from . import mpl

    out_dir = Path(out_dir)
    written = []
    t = columns["time"]
    units = units_of(out_dir) if units is None else units
    wanted = set(FIGURES if only is None else only)

    def unit(name, label):
        return with_unit(label, units.get(name) if name else None)

    def save(fig, name):
        path = out_dir / f"{name.removesuffix('.png')}.{fmt}"
        # fixed margins: tight_layout took a third of the figures' time and these layouts are simple
        fig.subplots_adjust(left=0.13, right=0.97, top=0.91, bottom=0.12, hspace=0.12)
        fig.savefig(path, dpi=110)
        written.append(path)

    def col(name):
        return None if name is None else columns.get(name)

    def mark(ax):
        if violation_time is not None:
            ax.axvline(violation_time, color="red", lw=0.8, ls=":", label=f"bound violated, t = {violation_time:.4g} s")

    many = len(analysis) > 1
    for loop in analysis:
        sig = loop.signals
        suffix = f"_{loop.label}" if many else ""
        title = f" ({loop.label})" if many else ""
        y, yr = col(sig.get("y")), col(sig.get("yr"))
        if (y is not None or yr is not None) and "tracking" in wanted:
            fig, ax = mpl.subplots(figsize=(7, 3.6))
            if yr is not None:
                ax.plot(*thin(t, yr), "r--", lw=1.2, label="$y_r$")
            if y is not None:
                ax.plot(*thin(t, y), "b-", lw=0.9, label="$y$")
            mark(ax)
            ax.set(xlabel="time (s)", ylabel=unit(sig.get("y") or sig.get("yr"), "output y, reference $y_r$"))
            ax.set_title(f"Desired trajectory and output{title}", loc="left")
            legend_above(ax)
            save(fig, f"tracking{suffix}.png")
        e1 = col(sig.get("e1"))
        if e1 is not None and "error_funnel" in wanted:
            fig, ax = mpl.subplots(figsize=(7, 3.6))
            lo, hi = col(sig.get("band_lower")), col(sig.get("band_upper"))
            if lo is not None and hi is not None:
                ax.plot(*thin(t, hi), "r--", lw=1.0, label="band edges")
                ax.plot(*thin(t, lo), "r--", lw=1.0)
            ax.plot(*thin(t, e1), "b-", lw=0.7, label="$e_1$")
            mark(ax)
            ax.set(xlabel="time (s)", ylabel=unit(sig.get("e1"), "tracking error $e_1$"))
            ax.set_title(f"Tracking error inside the prescribed band{title}", loc="left")
            legend_above(ax)
            save(fig, f"error_funnel{suffix}.png")
        states = [col(s) for s in sig.get("states", [])]
        if states and all(s is not None for s in states) and "states" in wanted:
            fig, axes = mpl.subplots(len(states), 1, figsize=(7, 1.9 * len(states) + 0.6), sharex=True)
            axes = np.atleast_1d(axes)
            for i, (ax, s) in enumerate(zip(axes, states), start=1):
                ax.plot(*thin(t, s), lw=0.7)
                ax.set_ylabel(unit(sig["states"][i - 1], f"$x_{i}$"))
            axes[0].set_title(f"States{title}", loc="left")
            axes[-1].set_xlabel("time (s)")
            save(fig, f"states{suffix}.png")
        v, aleph = col(sig.get("v")), col(sig.get("aleph"))
        if v is not None and aleph is not None and "v_aleph" in wanted:
            fig, (a1, a2) = mpl.subplots(2, 1, figsize=(7, 4.6), sharex=True)
            a1.plot(*thin(t, aleph), "b-", lw=0.6)
            a1.set_ylabel(unit(sig.get("aleph"), "aleph"))
            a1.set_title(f"Hysteresis output $\\aleph$ and input $v${title}", loc="left")
            a2.plot(*thin(t, v), "g-", lw=0.6)
            a2.set(ylabel=unit(sig.get("v"), "$v$"), xlabel="time (s)")
            save(fig, f"v_aleph{suffix}.png")
        if v is not None and aleph is not None and "hysteresis_loop" in wanted:
            half = t >= t[0] + 0.5 * (t[-1] - t[0])     # the steady oscillation, past the start-up transient
            fig, ax = mpl.subplots(figsize=(5.2, 4.4))
            ax.plot(*thin(v[half], aleph[half]), "b-", lw=0.4)
            ax.set(xlabel=unit(sig.get("v"), "input $v$"), ylabel=unit(sig.get("aleph"), "output aleph"))
            ax.set_title(f"Hysteresis loop, t >= {t[half][0]:.3g} s{title}", loc="left")
            save(fig, f"hysteresis_loop{suffix}.png")
        norms = [col(s) for s in sig.get("theta_norms", [])]
        if norms and all(s is not None for s in norms) and "theta_norms" in wanted:
            fig, ax = mpl.subplots(figsize=(7, 3.6))
            for i, s in enumerate(norms, start=1):
                ax.plot(*thin(t, s), lw=0.9, label=f"$\\|\\hat\\theta_{i}\\|$")
            ax.set(xlabel="time (s)", ylabel=unit(sig["theta_norms"][0], "norm"))
            ax.set_title(f"Weight estimates{title}", loc="left")
            legend_above(ax)
            save(fig, f"theta_norms{suffix}.png")
    if many and "errors_compared" in wanted:
        loops = [(a.label, col(a.signals.get("e1")), col(a.signals.get("band_lower")), col(a.signals.get("band_upper")))
                 for a in analysis]
        loops = [lp for lp in loops if lp[1] is not None]
        if len(loops) > 1:
            fig, ax = mpl.subplots(figsize=(7, 3.6))
            for label, e1, _, _ in loops:
                ax.plot(*thin(t, e1), lw=0.8, label=f"$e_1$, {label}")
            lo, hi = loops[0][2], loops[0][3]
            if lo is not None and hi is not None:
                ax.plot(*thin(t, hi), "k--", lw=0.8, label="band edges")
                ax.plot(*thin(t, lo), "k--", lw=0.8)
            ax.set(xlabel="time (s)", ylabel=unit(analysis[0].signals.get("e1"), "tracking error $e_1$"))
            ax.set_title("Tracking errors compared", loc="left")
            legend_above(ax, ncol=2)
            save(fig, "errors_compared.png")
    return written
