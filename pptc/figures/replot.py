"""``pptc plot``: a run's figures again, from its results.csv.

The loops (which column is e1, v, y ...) and the units come from the run folder's
``provenance.json``; for a run folder written before provenance existed, from the scenario file
named in its ``summary.json`` (:func:`analysis_of`).
"""

from __future__ import annotations

from pathlib import Path

from ..errors import RunFolderError, ScenarioError
from ..results.runfolder import load_run

__all__ = ["replot", "analysis_of", "load_for_figures"]


def analysis_of(run_dir: Path, run) -> tuple:
    """The analysis loops of a run: from its provenance.json, else from its scenario file."""
    from ..fmubuild import BUILTIN_NAMES
    from ..config.scenario import Analysis, load_scenario

    loops = run.provenance.get("analysis")
    if loops is not None:
        try:
            return tuple(Analysis(a["label"], dict(a["signals"]), float(a.get("min_frequency_hz", 0.5))) for a in loops)
        except (TypeError, KeyError, ValueError, AttributeError):
            raise RunFolderError("its analysis is not what pptc writes (a list of loops with label and signals)",
                                 run_dir / "provenance.json", "analysis") from None
    source = run.summary.get("source")
    try:
        return load_scenario(source, BUILTIN_NAMES).analysis
    except (ScenarioError, TypeError) as exc:
        raise RunFolderError(f"no provenance.json, and its scenario cannot be read: {exc}", run_dir) from None


def load_for_figures(run_dir):
    """A run folder with two rows or more (:func:`pptc.results.load_run`)."""
    run = load_run(Path(run_dir))
    if len(run.time) < 2:
        raise RunFolderError("results.csv has fewer than 2 rows, nothing to draw", run_dir)
    return run


def replot(run_dir, only=None, fmt="png") -> list[Path]:
    """Draw the run's figures again into ``run_dir`` from its results.csv; returns the files written."""
    from ..names import hint
    from .run_figures import FIGURES, FORMATS, write_figures

    if fmt not in FORMATS:
        raise RunFolderError(f"--format {fmt}: choose one of {', '.join(FORMATS)}")
    for name in only or ():
        if name not in FIGURES:
            raise RunFolderError(f"--only {name}: no such figure{hint(name, list(FIGURES))}; figures: "
                                 f"{', '.join(FIGURES)}")
    run = load_for_figures(run_dir)
    columns = {"time": run.time, **{k: v for k, v in run.variables.items() if v.dtype.kind == "f"}}
    analysis = analysis_of(Path(run_dir), run)
    if not analysis:
        raise RunFolderError("the scenario names no [[analysis]] loop, so there is nothing to draw", run_dir)
    violation = run.summary.get("violation_time")
    return write_figures(Path(run_dir), columns, analysis, violation, units=run.provenance.get("units", {}),
                         fmt=fmt, only=list(only) if only else None)
