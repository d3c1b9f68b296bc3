"""``pptc sweep``: run a study's points and write its table and figures.

Every point is a co-simulation in a worker process (:mod:`pptc.studies.pool`,
:mod:`pptc.studies.worker`), run as ``pptc run`` would from its typed description
(:class:`pptc.studies.points.PointSpec`). A point that fails is recorded with its message; the
study goes on. A point whose ``points/<id>/summary.json`` exists is not run again, unless it was
interrupted.

Outputs in the study folder (``runs/<study name>/`` by default): ``points.csv`` (and
``points.parquet`` when pyarrow is installed) with the varied values and every summary
metric per point; ``funnel_<block>.png`` (a strip over one varied parameter, a map over two);
``max_bound_ratio_distribution.png``; ``points/<id>/`` with each point's summary.json. With
``--find-max-step`` (:func:`pptc.studies.max_step.find_max_step`): ``max_step.json`` and
``points.csv`` of the steps tried.
"""

from __future__ import annotations

import csv
import os
import sys
from pathlib import Path

from ..config.study import Study
from ..errors import InputError
from ..results.summary import SWEEP_COLUMNS
from .points import clean_stale, point_spec
from .pool import execute
from .worker import reap

__all__ = ["run_study", "write_table", "nominal_values", "METRICS"]

METRICS = SWEEP_COLUMNS         # the columns taken from each point's summary.json (pptc.results.summary)


def nominal_values(study: Study, builtin_fmus=()):
    """``nominal(parameter)``: the base scenario's value, else the FMU's start value; the step for "step"."""
    from ..config.scenario import load_scenario
    from ..master.modeldesc import load_model_description
    from ..runner import resolve_fmus

    scenario = load_scenario(study.scenario_path, builtin_fmus)
    paths = resolve_fmus(scenario, log=lambda *_: None)
    by_name = {i.name: i for i in scenario.instances}
    cache = {}

    def nominal(parameter: str) -> float:
        if parameter == "step":
            return study.step
        inst, _, var = parameter.partition(".")
        if inst not in by_name:
            raise InputError(f"unknown instance {inst!r} in {parameter!r}", study.source)
        if var in by_name[inst].parameters:
            return by_name[inst].parameters[var]
        if inst not in cache:
            cache[inst] = {v.name: v for v in load_model_description(paths[inst]).modelVariables}
        v = cache[inst].get(var)
        if v is None or v.start is None:
            raise InputError(f"{parameter}: no such parameter with a start value, so no nominal value", study.source)
        return float(v.start)

    return nominal


def run_study(study: Study, out_dir: Path, workers: int | None = None, scheduler: str | None = None,
              quiet: bool = False, builtin_fmus=(), figures: bool = True) -> list[dict]:
    """Run every point (skipping those done) and write the table and figures; returns the rows."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    clean_stale(out_dir / "points")
    if figures:
        from ..figures.mpl import preload

        preload()           # matplotlib is imported while the points run
    points = study.points(nominal_values(study, builtin_fmus))
    specs = [point_spec(study, p, out_dir) for p in points]
    bar = None
    if not quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(specs), unit="point", desc=study.name)
    rows, ending = {}, []
    try:
        try:
            for row in execute(specs, workers or os.cpu_count() or 1, scheduler,
                                (lambda: bar.update(1)) if bar is not None else (lambda: None), ending):
                rows[row["point"]] = row
        finally:
            if bar is not None:
                bar.close()
        ordered = [rows[s.id] for s in specs if s.id in rows]
        write_table(out_dir, ordered)
        if figures:
            from ..figures.study_figures import write_sweep_figures

            write_sweep_figures(out_dir, study, ordered)
    finally:
        reap(ending)        # the workers exited while the table and figures were written
    return ordered


def write_table(out_dir: Path, rows: list[dict]) -> None:
    """points.csv (and points.parquet if pyarrow is installed)."""
    keys: list[str] = []
    for row in rows:
        for k in row:
            if k not in keys:
                keys.append(k)
    tail = [k for k in ("step",) + METRICS + ("funnel_held",) if k in keys]
    varied = [k for k in keys if k not in ("point", "block") and k not in tail]
    columns = ["point", "block"] + [k for k in varied if not k.startswith("set ")] + \
        [k for k in varied if k.startswith("set ")] + tail
    with open(out_dir / "points.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for row in rows:
            w.writerow(["" if row.get(c) is None else row.get(c) for c in columns])
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return
    table = pa.table({c: [row.get(c) for row in rows] for c in columns})
    pq.write_table(table, out_dir / "points.parquet")
