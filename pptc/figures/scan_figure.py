"""The figure of a ``--find-max-step`` scan: each step tried against its ratio and its effort.

``max_step.png``: one panel per metric, sharing the step axis (log): max |e1| / band edge, max
|v|, max |aleph| and any other metric the study's ``[criteria]`` bound; the steps that held (the
funnel and the criteria) as green dots, those that did not as red crosses, each bound as a dashed
line, and the safe step as a dotted vertical line.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..results.files import save_figure
from . import layout

__all__ = ["write_scan_figure", "SCAN_LABELS"]

SCAN_LABELS = {"max_bound_ratio": "max |e1| / band edge", "max_abs_v": "max |v|", "max_abs_aleph": "max |aleph|",
               "rms_e1_last_10s": "RMS e1, last 10 s", "v_total_variation_per_s": "v total variation (/s)",
               "v_dominant_frequency_hz": "v dominant frequency (Hz)"}
"""The y label of each metric's panel."""


def _value(entry: dict, metric: str) -> float:
    v = entry.get(metric)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan


def _panel(ax, evaluations, metric: str, bound, safe) -> None:
    """One metric against the step: held and failed steps marked, the bound and the safe step drawn.
    Any data draws: NaN and infinities are left out, magnitudes beyond :data:`layout.CEILING` drawn
    at it, and the panel says how many of each; the scale follows the data (:func:`layout.choose_scale`)."""
    values, clipped, not_finite = layout.drawable([_value(e, metric) for e in evaluations])
    for ok, style, label in ((True, dict(marker="o", color="tab:green", ls=""), "held"),
                             (False, dict(marker="x", color="tab:red", ls=""), "failed (see max_step.json)")):
        pts = [(e["step"], v) for e, v in zip(evaluations, values) if (not e.get("failed")) == ok and not math.isnan(v)]
        if pts:
            ax.plot(*zip(*pts), ms=4, label=label, **style)
    if metric == "max_bound_ratio":
        ax.axhline(1.0, color="k", lw=0.8, ls="--", label="band edge")
    if bound is not None and math.isfinite(bound) and abs(bound) <= layout.CEILING:
        ax.axhline(bound, color="tab:purple", lw=0.9, ls="--", label="criterion bound")
    if safe is not None:
        ax.axvline(safe, color="tab:blue", lw=0.9, ls=":", label=f"safe step {safe:g} s")
    scale = layout.choose_scale(values)
    if scale != "linear":
        ax.set_yscale(scale)
    layout.note(ax, layout.limits_note(clipped, not_finite))
    ax.set_ylabel(SCAN_LABELS.get(metric, metric), fontsize="small")
    ax.set_xscale("log")


def write_scan_figure(path: Path, result: dict) -> Path | None:
    """Draw ``max_step.png`` from a scan's result (:func:`pptc.studies.max_step.find_max_step`).

    Parameters
    ----------
    path : Path
        The file to write (PNG).
    result : dict
        With ``evaluations`` (each with ``step``, ``failed`` and the metrics), ``criteria``,
        ``safe_step`` and ``study``.

    Returns
    -------
    Path or None
        ``path``; None when the figure could not be drawn (said in one line: :func:`mpl.guarded`).
    """
    from . import mpl

    return mpl.guarded(path, _draw, Path(path), result)


def _draw(path: Path, result: dict) -> Path:
    from . import mpl

    criteria = result.get("criteria") or {}
    metrics = ["max_bound_ratio", "max_abs_v", "max_abs_aleph"] + [c for c in criteria if c not in
                                                                   ("max_bound_ratio", "max_abs_v", "max_abs_aleph")]
    evaluations = result["evaluations"]
    fig, axes = mpl.subplots(len(metrics), 1, figsize=(8.6, 1.9 * len(metrics) + 1.0), sharex=True, squeeze=False)
    for ax, metric in zip(axes[:, 0], metrics):
        _panel(ax, evaluations, metric, criteria.get(metric), result.get("safe_step"))
    top = axes[0, 0]
    bounds = ", ".join(f"{k} <= {v:g}" for k, v in criteria.items())
    top.set_title(f"{result.get('study', '')}: the steps tried" + (f"; criteria {bounds}" if bounds else ""),
                  loc="left", fontsize="small")
    handles: dict = {}
    for ax in axes[:, 0]:
        handles.update(zip(*reversed(ax.get_legend_handles_labels())))
    top.legend(list(handles.values()), list(handles), loc="upper left", bbox_to_anchor=(1.01, 1.0),
               fontsize="small", frameon=False)           # outside the plot area: off the data
    axes[-1, 0].set_xlabel("communication step (s)")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    return Path(path)
