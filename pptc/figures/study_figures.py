"""Figures of a study: where the funnel held, the distribution of max_bound_ratio, and for each
Monte-Carlo block every metric against every sampled parameter.

- ``funnel_<block>.png``: a strip over one varied parameter, a map over two;
- ``max_bound_ratio_distribution.png``: the histogram over all points;
- ``scatter_<block>.png`` (Monte-Carlo blocks): a panel per metric and sampled parameter, with the
  correlation coefficient (Pearson's r over the points with a finite value) in its title and the
  study's criterion bound, if any, as a dashed line.

Any data draws (diverged points with |v| ~ 1e289, infinities, NaN, constant metrics): values beyond
:data:`pptc.figures.layout.CEILING` are drawn at it and the panel says how many, the scale follows
the data; a figure that fails anyway is left out in one line, the table stands.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..results.files import save_figure
from . import layout

__all__ = ["write_sweep_figures", "write_scatter_figure", "correlation", "SCATTER_METRICS"]

SCATTER_METRICS = ("max_bound_ratio", "rms_e1_last_10s", "max_abs_v", "max_abs_aleph", "v_total_variation_per_s",
                   "v_dominant_frequency_hz")
"""The metrics of a Monte-Carlo block's scatter figure, one row of panels each."""


def _ratio(row):
    r = row.get("max_bound_ratio")
    return float(r) if isinstance(r, (int, float)) and math.isfinite(r) else float("nan")


def _number(row, key):
    v = row.get(key)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else float("nan")


def correlation(x, y):
    """Pearson's r of the pairs where both are finite; None for fewer than 3 or a constant one."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return None
    with np.errstate(all="ignore"):     # diverged points (|v| ~ 1e289) overflow the products: r is then None
        r = float(np.corrcoef(x, y)[0, 1])
    return r if math.isfinite(r) else None


def _held(row) -> bool:
    return bool(row["funnel_held"]) and row.get("criteria_held", True) is not False


def write_scatter_figure(path: Path, study, block, rows: list[dict]) -> Path | None:
    """``scatter_<block>.png``: each metric (a row of panels) against each sampled parameter (a
    column), the points that held (funnel and criteria) and those that did not marked apart, r in
    each panel's title; None (nothing written) when no metric has a finite value."""
    from . import mpl

    labels = [a.label for a in block.axes]
    metrics = [m for m in SCATTER_METRICS if any(math.isfinite(_number(r, m)) for r in rows)]
    if not metrics:
        return None
    held = np.array([_held(r) for r in rows])
    fig, axes = mpl.subplots(len(metrics), len(labels), figsize=(3.4 * len(labels) + 1.6, 2.2 * len(metrics)),
                             squeeze=False)
    fig.set_layout_engine("constrained")        # room for the legend outside the panels
    for j, (label, axis) in enumerate(zip(labels, block.axes)):
        x = np.array([_number(r, label) for r in rows])
        for i, metric in enumerate(metrics):
            ax = axes[i, j]
            raw = np.array([_number(r, metric) for r in rows])
            y, clipped, _ = layout.drawable(raw)
            ax.plot(x[held], y[held], "o", color="tab:green", ms=3, label="held")
            ax.plot(x[~held], y[~held], "x", color="tab:red", ms=4, label="not held (see points.csv)")
            if metric in study.criteria and abs(study.criteria[metric]) <= layout.CEILING:
                ax.axhline(study.criteria[metric], color="tab:purple", ls="--", lw=0.9, label="criterion bound")
            if layout.choose_scale(y) != "linear":
                ax.set_yscale(layout.choose_scale(y))
            layout.note(ax, layout.limits_note(clipped, 0))
            r = correlation(x, raw)
            ax.set_title("r = -" if r is None else f"r = {r:+.2f}", fontsize="small", loc="left")
            if axis.log:
                ax.set_xscale("log")
            if j == 0:
                ax.set_ylabel(metric, fontsize="small")
            if i == len(metrics) - 1:
                ax.set_xlabel(label, fontsize="small")
    handles: dict = {}
    for ax in axes.flat:
        handles.update(zip(*reversed(ax.get_legend_handles_labels())))
    fig.legend(list(handles.values()), list(handles), loc="outside upper right", ncols=3, fontsize="small",
               frameon=False)
    fig.suptitle(f"{study.name}: {block.name}, {len(rows)} draws", x=0.02, ha="left", fontsize="medium")
    save_figure(fig, path, dpi=100)
    return Path(path)


def _strip(ax, block, labels, brows) -> None:
    """One varied parameter: the ratio of each point, held, violated and failed marked apart."""
    held = np.array([bool(r["funnel_held"]) for r in brows])
    failed = np.array([r["status"] == "error" for r in brows])
    unmet = np.array([r.get("criteria_held") is False for r in brows]) & held
    ratio = np.array([_ratio(r) for r in brows])
    x = np.array([float(r[labels[0]]) for r in brows])
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="band edge")
    for mask, style, label in ((held & ~unmet, "go", "funnel held"), (unmet, "^", "funnel held, criteria not"),
                               (~held & ~failed, "rx", "violated"), (failed, "ks", "failed (see table)")):
        if mask.any():
            y = np.where(np.isfinite(ratio[mask]), ratio[mask], 0.0)
            ax.plot(x[mask], np.minimum(y, 2.0), style, label=label, **({"color": "tab:orange"} if style == "^"
                                                                          else {}))
    ax.set(xlabel=labels[0], ylabel="max |e1| / band edge (clipped at 2)")
    if block.axes[0].log:
        ax.set_xscale("log")


def _map(fig, ax, block, labels, brows) -> None:
    """Two varied parameters: the points that held coloured by their ratio, the others crossed."""
    held = np.array([_held(r) for r in brows])
    ratio = np.array([_ratio(r) for r in brows])
    x = np.array([float(r[labels[0]]) for r in brows])
    y = np.array([float(r[labels[1]]) for r in brows])
    sc = ax.scatter(x[held], y[held], c=ratio[held], cmap="viridis", vmin=0, vmax=1, s=60, label="held")
    if (~held).any():
        ax.scatter(x[~held], y[~held], marker="x", c="red", s=60, label="violated, failed or criteria not met")
    fig.colorbar(sc, ax=ax, label="max |e1| / band edge")
    ax.set(xlabel=labels[0], ylabel=labels[1])
    if block.axes[0].log:
        ax.set_xscale("log")
    if block.axes[1].log:
        ax.set_yscale("log")


def _distribution(path: Path, study, rows) -> Path | None:
    """The histogram of max_bound_ratio over the points with one; None when none has."""
    from . import mpl

    ratios = np.array([_ratio(r) for r in rows])
    ratios = ratios[np.isfinite(ratios)]
    if not ratios.size:
        return None
    fig, ax = mpl.subplots(figsize=(6.4, 3.8))
    ax.hist(np.minimum(ratios, 2.0), bins=min(30, max(5, ratios.size // 2)), color="tab:blue")
    ax.axvline(1.0, color="r", ls="--", label="band edge")
    ax.set(xlabel="max |e1| / band edge (clipped at 2)", ylabel="points",
           title=f"{study.name}: distribution over {ratios.size} points")
    ax.legend(loc="best")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    return Path(path)


def write_sweep_figures(out_dir: Path, study, rows: list[dict], say=None) -> list[Path]:
    """Write the study's figures (see the module docstring); returns the files written. A figure that
    cannot be drawn is left out, in one line to ``say`` (default: stderr; :func:`mpl.guarded`): the
    table written before stands."""
    from . import mpl

    written = []
    for block in study.blocks:
        brows = [r for r in rows if r["block"] == block.name]
        if block.kind == "montecarlo" and brows:
            path = Path(out_dir) / f"scatter_{block.name}.png"
            written.append(mpl.guarded(path, write_scatter_figure, path, study, block, brows, say=say))
        if brows and len(block.axes) <= 2:
            path = Path(out_dir) / f"funnel_{block.name}.png"
            written.append(mpl.guarded(path, _funnel, path, study, block, brows, say=say))
    path = Path(out_dir) / "max_bound_ratio_distribution.png"
    written.append(mpl.guarded(path, _distribution, path, study, rows, say=say))
    return [p for p in written if p is not None]


def _funnel(path: Path, study, block, brows) -> Path:
    """``funnel_<block>.png``: a strip over one varied parameter, a map over two."""
    from . import mpl

    labels = [a.label for a in block.axes]
    fig, ax = mpl.subplots(figsize=(6.4, 4.2))
    if len(labels) == 1:
        _strip(ax, block, labels, brows)
    else:
        _map(fig, ax, block, labels, brows)
    ax.set_title(f"{study.name}: {block.name}")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    return path
