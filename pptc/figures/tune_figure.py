"""The convergence figure of ``pptc tune``: how the best design's value fell, generation by generation.

``convergence.png``: the best value so far (a line) and every design's value (dots; those that do
not hold, valued at the penalty, in red on their own band at the top) against the designs evaluated,
log scale on both axes where the values span more than a decade.
"""

from __future__ import annotations

from pathlib import Path

from ..results.files import save_figure
from .mpl import subplots

__all__ = ["write_convergence_figure"]


def write_convergence_figure(path: Path, values: list[tuple[float, bool]], penalty: float, title: str) -> Path:
    """Draw the figure from every design's ``(value, holds)`` in the order evaluated."""
    fig, ax = subplots(figsize=(7.0, 4.2))
    held = [(i + 1, v) for i, (v, ok) in enumerate(values) if ok]
    failed = [(i + 1, v) for i, (v, ok) in enumerate(values) if not ok]
    best, curve = float("inf"), []
    for i, (v, ok) in enumerate(values):
        if ok and v < best:
            best = v
        if best < float("inf"):
            curve.append((i + 1, best))
    if held:
        ax.plot(*zip(*held), ".", ms=3, color="tab:blue", alpha=0.4, label="a design that holds")
    if curve:
        ax.step(*zip(*curve), where="post", color="k", lw=1.4, label="best so far")
    if failed and held:
        top = max(v for _, v in held)
        ax.plot([i for i, _ in failed], [top * 1.5] * len(failed), "x", ms=3, color="tab:red", alpha=0.5,
                label=f"breaks the funnel or a criterion (value >= {penalty:g}; drawn at the top)")
    elif failed:                # none held: their penalties, which fall as they hold longer
        ax.plot(*zip(*failed), "x", ms=3, color="tab:red", alpha=0.5,
                label=f"breaks the funnel or a criterion: {penalty:g} x (2 - fraction of the horizon held)")
    ax.set_xlabel("designs evaluated (each on every draw)")
    ax.set_ylabel("objective (lower is better)")
    if held and max(v for _, v in held) > 10 * min(v for _, v in held):
        ax.set_yscale("log")
    ax.set_title(title, fontsize="medium")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small")
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)
