"""Figures of a study: where the funnel held, and the distribution of max_bound_ratio."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["write_sweep_figures"]


def _ratio(row):
    r = row.get("max_bound_ratio")
    return float(r) if isinstance(r, (int, float)) and math.isfinite(r) else float("nan")


def write_sweep_figures(out_dir: Path, study, rows: list[dict]) -> list[Path]:
    from . import mpl

    written = []
    for block in study.blocks:
        brows = [r for r in rows if r["block"] == block.name]
        labels = [a.label for a in block.axes]
        if not brows or len(labels) > 2:
            continue
        held = np.array([bool(r["funnel_held"]) for r in brows])
        failed = np.array([r["status"] == "error" for r in brows])
        ratio = np.array([_ratio(r) for r in brows])
        x = np.array([float(r[labels[0]]) for r in brows])
        fig, ax = mpl.subplots(figsize=(6.4, 4.2))
        if len(labels) == 1:
            ax.axhline(1.0, color="k", lw=0.8, ls="--", label="band edge")
            for mask, style, label in ((held, "go", "funnel held"), (~held & ~failed, "rx", "violated"),
                                       (failed, "ks", "failed (see table)")):
                if mask.any():
                    y = np.where(np.isfinite(ratio[mask]), ratio[mask], 0.0)
                    ax.plot(x[mask], np.minimum(y, 2.0), style, label=label)
            ax.set(xlabel=labels[0], ylabel="max |e1| / band edge (clipped at 2)")
            if block.axes[0].log:
                ax.set_xscale("log")
        else:
            y = np.array([float(r[labels[1]]) for r in brows])
            sc = ax.scatter(x[held], y[held], c=ratio[held], cmap="viridis", vmin=0, vmax=1, s=60,
                            label="funnel held")
            if (~held).any():
                ax.scatter(x[~held], y[~held], marker="x", c="red", s=60, label="violated or failed")
            fig.colorbar(sc, ax=ax, label="max |e1| / band edge")
            ax.set(xlabel=labels[0], ylabel=labels[1])
            if block.axes[0].log:
                ax.set_xscale("log")
            if block.axes[1].log:
                ax.set_yscale("log")
        ax.set_title(f"{study.name}: {block.name}")
        ax.legend(loc="best", fontsize=8)
        fig.tight_layout()
        path = Path(out_dir) / f"funnel_{block.name}.png"
        fig.savefig(path, dpi=110)
        written.append(path)
    ratios = np.array([_ratio(r) for r in rows])
    ratios = ratios[np.isfinite(ratios)]
    if ratios.size:
        fig, ax = mpl.subplots(figsize=(6.4, 3.8))
        ax.hist(np.minimum(ratios, 2.0), bins=min(30, max(5, ratios.size // 2)), color="tab:blue")
        ax.axvline(1.0, color="r", ls="--", label="band edge")
        ax.set(xlabel="max |e1| / band edge (clipped at 2)", ylabel="points",
               title=f"{study.name}: distribution over {ratios.size} points")
        ax.legend()
        fig.tight_layout()
        path = Path(out_dir) / "max_bound_ratio_distribution.png"
        fig.savefig(path, dpi=110)
        written.append(path)
    return written
