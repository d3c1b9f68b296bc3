"""``pptc compare``: several runs overlaid (e1 in its band, v, y against y_r), their metrics side by side.

Every analysis loop of every run is compared: a column (and a curve) per run and loop, named after
the run folder, after the loop when one run is given (``pptc compare runs/example3``: MTN against
RBF), or ``<run>: <loop>`` when runs of several loops are given.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from ..errors import OutputError, RunFolderError
from ..results.files import save_figure, write_file
from .replot import analysis_of, load_for_figures
from .run_figures import FORMATS, legend_above, thin, with_unit

__all__ = ["compare", "format_table", "METRICS"]

# (summary key, row label); per loop for the loop metrics
METRICS = (("status", "status"), ("t_end", "t_end (s)"), ("step", "step (s)"), ("order", "order"),
           ("max_bound_ratio", "max |e1|/edge"), ("rms_e1_last_10s", "RMS e1, last 10 s"),
           ("max_abs_v", "max |v|"), ("max_abs_aleph", "max |aleph|"),
           ("v_total_variation_per_s", "v total variation (/s)"), ("v_dominant_frequency_hz", "v dominant frequency (Hz)"),
           ("violation_time", "violation time (s)"), ("wall_s", "wall time (s)"))
LOOP_KEYS = {"max_bound_ratio", "rms_e1_last_10s", "max_abs_v", "max_abs_aleph", "v_total_variation_per_s",
             "v_dominant_frequency_hz", "violation_time"}


def _labels(dirs) -> list[str]:
    names = [Path(d).name for d in dirs]
    if len(set(names)) == len(names):
        return names
    return [str(d) for d in dirs]


def _columns(run_dirs, runs):
    """(run, loop or None, label) per column: every analysis loop of every run."""
    names = _labels(run_dirs)
    loops = [analysis_of(Path(d), r) or (None,) for d, r in zip(run_dirs, runs)]
    several = any(len(ls) > 1 for ls in loops)
    columns = []
    for run, name, run_loops in zip(runs, names, loops):
        for loop in run_loops:
            if loop is None or not several:
                label = name
            else:
                label = loop.label if len(runs) == 1 else f"{name}: {loop.label}"
            columns.append((run, loop, label))
    return columns


def _fmt(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return format(value, ".4g")
    return str(value)


def compare(run_dirs, out_dir, fmt="png") -> tuple[list[list[str]], list[Path]]:
    """Overlay e1 in its band, v, and y against y_r of every loop of several runs (or of one run
    with several loops); their metrics side by side.

    Writes ``compare.csv`` (a row per metric, a column per run and loop (see the module
    docstring), then every parameter whose value differs between the runs) and
    ``compare.<fmt>`` into ``out_dir``. Returns (rows, files); the first row is the header."""
    if fmt not in FORMATS:
        raise RunFolderError(f"--format {fmt}: choose one of {', '.join(FORMATS)}")
    if not run_dirs:
        raise RunFolderError("give two run folders or more, or one with several analysis loops")
    runs = [load_for_figures(d) for d in run_dirs]
    columns = _columns(run_dirs, runs)
    if len(columns) < 2:
        raise RunFolderError("give two run folders or more, or one with several analysis loops")
    runs, loops, labels = (list(c) for c in zip(*columns))
    rows = [["metric", *labels]] + _metric_rows(runs, loops) + _parameter_rows(runs)
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        text = io.StringIO()
        csv.writer(text, lineterminator="\n").writerows(rows)
        write_file(out_dir / "compare.csv", text.getvalue())
    except OSError as exc:
        raise OutputError(f"cannot write: {exc.strerror or exc}", out_dir) from None
    figure = out_dir / f"compare.{fmt}"
    _draw(runs, loops, labels, figure)
    return rows, [out_dir / "compare.csv", figure]


def _metric_rows(runs, loops) -> list[list[str]]:
    """One row per :data:`METRICS` entry (loop metrics from each column's loop)."""
    rows = []
    for key, label in METRICS:
        values = []
        for run, loop in zip(runs, loops):
            s = run.summary
            if key in ("step", "order"):
                values.append(s.get("experiment", {}).get(key))
            elif key in LOOP_KEYS and loop is not None and loop.label in s.get("loops", {}):
                values.append(s["loops"][loop.label].get(key))
            else:
                values.append(s.get(key))
        if key == "rms_e1_last_10s":
            windows = {min(10.0, (r.summary.get("t_end") or 0.0) - r.summary.get("experiment", {}).get("start", 0.0))
                       for r in runs}
            if max(windows) < 10.0:
                label = f"RMS e1, last {max(windows):g} s" if len(windows) == 1 else "RMS e1, whole run (< 10 s)"
        rows.append([label, *[_fmt(v) for v in values]])
    return rows


def _parameter_rows(runs) -> list[list[str]]:
    """One row per parameter whose value differs between the runs (from their provenance)."""
    params = [r.provenance.get("parameters", {}) for r in runs]
    rows = []
    for name in sorted({f"{i}.{p}" for ps in params for i, vs in ps.items() for p in vs}):
        inst, _, p = name.partition(".")
        values = [ps.get(inst, {}).get(p) for ps in params]
        if len({json.dumps(v) for v in values}) > 1:
            rows.append([name, *[_fmt(v) for v in values]])
    return rows


def _draw(runs, loops, labels, figure: Path) -> None:
    """The three overlays: e1 in its band, v, y against y_r."""
    from . import mpl

    fig, (ax_e, ax_v, ax_y) = mpl.subplots(3, 1, figsize=(8, 8.4), sharex=True)
    colours = mpl.colour_cycle()
    units = runs[0].provenance.get("units", {})
    for k, (run, loop, label) in enumerate(zip(runs, loops, labels)):
        if loop is not None:
            _overlay(run, loop.signals, label, colours[k % len(colours)], ax_e, ax_v, ax_y)
    sig0 = loops[0].signals if loops[0] is not None else {}
    ax_e.set_ylabel(with_unit("$e_1$", units.get(sig0.get("e1"))))
    ax_e.set_title("e1 in its band (dashed: band edges)", loc="left")
    legend_above(ax_e)
    ax_v.set_ylabel(with_unit("$v$", units.get(sig0.get("v"))))
    ax_v.set_title("Control command v", loc="left")
    ax_y.set_ylabel(with_unit("$y$, $y_r$", units.get(sig0.get("y"))))
    ax_y.set_title("Output y against the reference $y_r$ (dotted)", loc="left")
    ax_y.set_xlabel("time (s)")
    fig.subplots_adjust(left=0.12, right=0.97, top=0.95, bottom=0.07, hspace=0.3)
    save_figure(fig, figure, dpi=110)


def _overlay(run, sig, label, c, ax_e, ax_v, ax_y) -> None:
    t = run.time

    def col(key):
        name = sig.get(key)
        return run.variables.get(name) if name else None

    e1, lo, hi, v, y, yr = col("e1"), col("band_lower"), col("band_upper"), col("v"), col("y"), col("yr")
    if e1 is not None:
        ax_e.plot(*thin(t, e1), color=c, lw=0.7, label=label)
    if lo is not None and hi is not None:
        ax_e.plot(*thin(t, hi), color=c, lw=0.8, ls="--")
        ax_e.plot(*thin(t, lo), color=c, lw=0.8, ls="--")
    if v is not None:
        ax_v.plot(*thin(t, v), color=c, lw=0.6, label=label)
    if y is not None:
        ax_y.plot(*thin(t, y), color=c, lw=0.9, label=f"y, {label}")
    if yr is not None:
        ax_y.plot(*thin(t, yr), color=c, lw=1.0, ls=":", label=f"$y_r$, {label}")


def format_table(rows) -> str:
    """The rows as an aligned text table."""
    widths = [max(len(r[j]) for r in rows) for j in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) if j == 0 else cell.rjust(w) for j, (cell, w) in enumerate(zip(r, widths)))
             for r in rows]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)
