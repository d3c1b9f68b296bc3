"""``pptc sweep``: run a study's points and write its table and figures.

Every point is a co-simulation in a worker process (:mod:`pptc.studies.pool`,
:mod:`pptc.studies.worker`), run as ``pptc run`` would from its typed description
(:class:`pptc.studies.points.PointSpec`), once the parameters the study names are checked against
the FMUs (:func:`pptc.studies.check.check_parameters`). A point that fails is recorded with its
message; the study goes on. A point whose ``points/<id>/summary.json`` exists is not run again,
unless it was interrupted; the folders of failed points that are no longer points of the study (a
study changed since) are removed (:func:`clean_failed`).

Outputs in the study folder (``runs/<study name>/`` by default): ``points.csv`` (and
``points.parquet`` when pyarrow is installed) with the varied values and every summary
metric per point (with ``criteria_held`` and ``criteria_failed`` when the study has
``[criteria]``); the figures of :func:`pptc.figures.study_figures.write_sweep_figures`;
``points/<id>/`` with each point's summary.json. With ``--find-max-step``
(:func:`pptc.studies.max_step.find_max_step`): ``max_step.json``, ``max_step.png`` and
``points.csv`` of the steps tried.
"""

from __future__ import annotations

import itertools
import os
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path

from ..fmubuild import BUILTIN_NAMES
from ..config.study import Study
from ..results.files import write_file
from ..results.summary import SWEEP_COLUMNS
from ..runner.outdir import folder_lock
from .check import check_parameters, check_size, point_count
from .points import LazySpecs, clean_stale, iter_point_specs, point_specs, read_summary, table_text
from .pool import execute
from .worker import reap

__all__ = ["run_study", "StudyRun", "write_table", "nominal_values", "clean_failed", "FAILED", "METRICS"]

METRICS = SWEEP_COLUMNS         # the columns taken from each point's summary.json (pptc.results.summary)

FAILED = ("error", "timed_out", "write_failed")
"""The statuses of a point that failed (no result: the funnel neither held nor was violated)."""


@dataclass
class StudyRun:
    """What :func:`run_study` did: the rows (in the study's order) and the files it wrote."""

    rows: list
    written: list = field(default_factory=list)     # Paths: points.csv, points.parquet, the figures
    removed: int = 0                                # folders of failed points no longer in the study
    engine: str = "fmu"                             # the engine the points ran on

    @property
    def all_failed(self) -> bool:
        """Every point failed (none ended with a result)."""
        return bool(self.rows) and all(r["status"] in FAILED for r in self.rows)


def nominal_values(study: Study, builtin_fmus=()):
    """``nominal(parameter)``: :meth:`pptc.studies.check.StudyParameters.nominal`, once every
    parameter the study names is checked (:func:`pptc.studies.check.check_parameters`)."""
    return check_parameters(study, builtin_fmus).nominal


def clean_failed(points_dir: Path, keep) -> int:
    """Remove ``points/<id>`` folders of failed points (:data:`FAILED`) whose id is not in ``keep``,
    other than the steps of a ``--find-max-step`` scan; returns how many. Points with a result are
    kept (they are reused if the study names them again)."""
    removed = 0
    try:
        entries = [e for e in Path(points_dir).iterdir() if e.is_dir() and not e.name.startswith(".")]
    except OSError:
        return 0
    for entry in entries:
        summary = read_summary(entry)
        if entry.name in keep or summary is None or summary.get("status") not in FAILED:
            continue
        if (summary.get("study_point") or {}).get("block") == "max_step":
            continue
        shutil.rmtree(entry, ignore_errors=True)
        removed += 1
    return removed


def run_study(study: Study, out_dir: Path, workers: int | None = None, scheduler: str | None = None,
              quiet: bool = False, builtin_fmus=(), figures: bool = True, known=None, engine: str | None = None,
              say=None) -> StudyRun:
    """Check the study's parameters, run every point (skipping those done), write the table and figures.

    ``known``: the study's parameters checked already (:func:`pptc.studies.check.check_parameters`).
    ``engine``: ``"fmu"`` or ``"batch"`` (default: the study's ``run.engine``); a study the batch engine
    cannot run goes on the FMU engine, and ``say`` (a function of one line) is told why.

    Raises
    ------
    pptc.errors.ScenarioError
        A parameter the study names that its FMU does not have, or too many points for the engine
        asked for (:func:`pptc.studies.check.check_size`): before anything is run or written.
    pptc.errors.OutputError
        Another pptc sweep or tune is writing ``out_dir`` now (:func:`pptc.runner.outdir.folder_lock`).
    """
    if engine not in (None, study.engine):     # sized for the engine the points run on
        check_size(study, workers, engine)
    pool = None
    if (engine or study.engine) == "batch":     # a large batch study's workers start while its points are drawn
        from .batch_run import early_pool

        pool = early_pool(study, workers or os.cpu_count() or 1, scheduler)
    try:
        out_dir = Path(out_dir)
        specs = _specs(study, known.nominal if known is not None else nominal_values(study, builtin_fmus), out_dir,
                       pool is not None)
        out_dir.mkdir(parents=True, exist_ok=True)
        with folder_lock(out_dir, "sweep"):
            return _run_points(study, specs, out_dir, workers, scheduler, quiet, builtin_fmus, figures, engine, say,
                               pool)
    finally:
        if pool is not None:
            pool.close()


def _specs(study: Study, nominal, out_dir: Path, lazy: bool):
    """The study's point specs: made as the batch engine asks for them when its workers started early
    (:class:`pptc.studies.points.LazySpecs`: the first chunks run while the later points are drawn), else
    all at once; every block's values drawn here either way (what can fail fails before any folder)."""
    points = study.iter_points(nominal)
    if not lazy:
        return point_specs(study, points, out_dir)
    first = next(points, None)
    head = [] if first is None else [first]
    return LazySpecs(point_count(study), iter_point_specs(study, itertools.chain(head, points), out_dir))


def _run_points(study: Study, specs, out_dir: Path, workers, scheduler, quiet: bool, builtin_fmus, figures: bool,
                engine, say, pool=None) -> StudyRun:
    batch = _batch_rows(study, specs, engine or study.engine, workers, scheduler, builtin_fmus, say or (lambda line: None),
                        pool)
    if batch is None:
        clean_stale(out_dir / "points")
    done = StudyRun([], removed=0 if batch is not None else clean_failed(out_dir / "points", {s.id for s in specs}),
                    engine="fmu" if batch is None else "batch")
    if figures and batch is None:
        from ..figures.mpl import preload

        preload()           # matplotlib is imported while the points run (not with forked batch workers)
    bar = None
    if not quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(specs), unit="point", desc=study.name)
    rows: dict = {}
    ending: list = []
    try:
        try:
            if batch is not None:
                results = batch(lambda n: bar.update(n) if bar is not None else None)
            else:
                results = execute(specs, workers or os.cpu_count() or 1, scheduler,
                                  (lambda: bar.update(1)) if bar is not None else (lambda: None), ending)
            for row in results:
                rows[row["point"]] = row
        finally:
            if bar is not None:
                bar.close()
            done.rows = [rows[s.id] for s in specs if s.id in rows]
            if batch is not None and len(done.rows) < len(specs):     # interrupted: what is done is kept
                done.written = write_table(out_dir, done.rows)
        done.written = write_table(out_dir, done.rows)
        if figures:
            from ..figures.study_figures import write_sweep_figures

            done.written += write_sweep_figures(out_dir, study, done.rows)
    finally:
        reap(ending)        # the workers exited while the table and figures were written
    return done


def _batch_rows(study: Study, specs, engine: str, workers, scheduler, builtin_fmus, say, pool=None):
    """``rows(progress)`` yielding the points' rows from the batch engine, or None: the FMU engine
    (asked for, or the batch engine cannot run this study: ``say`` is told why in one line). ``pool``:
    workers started already (:func:`pptc.studies.batch_run.early_pool`)."""
    if engine != "batch":
        return None
    from ..config.scenario import load_scenario
    from .batch_points import batch_reason, batch_setup
    from .batch_run import batch_rows

    scenario = load_scenario(study.scenario_path, builtin_fmus or BUILTIN_NAMES).with_overrides(order=study.order)
    reason = batch_reason(scenario)
    rows = None if reason is not None else batch_rows(batch_setup(scenario), scenario, specs,
                                                      workers or os.cpu_count() or 1, scheduler, pool=pool)
    if isinstance(rows, str):
        reason = rows
    if reason is not None:
        if pool is not None:
            pool.close()
        say(f"{study.name}: runs on the FMU engine: {reason}")
        return None
    return rows


def write_table(out_dir: Path, rows: list[dict]) -> list[Path]:
    """points.csv (and points.parquet if pyarrow is installed); returns the files written."""
    keys = list(dict.fromkeys(itertools.chain.from_iterable(rows)))
    tail = [k for k in ("step",) + METRICS + ("funnel_held", "criteria_held", "criteria_failed") if k in keys]
    varied = [k for k in keys if k not in ("point", "block") and k not in tail]
    columns = ["point", "block"] + [k for k in varied if not k.startswith("set ")] + \
        [k for k in varied if k.startswith("set ")] + tail
    write_file(out_dir / "points.csv", table_text(columns, rows))
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return [out_dir / "points.csv"]
    table = pa.table({c: [row.get(c) for row in rows] for c in columns})
    pq.write_table(table, out_dir / "points.parquet")
    return [out_dir / "points.csv", out_dir / "points.parquet"]
