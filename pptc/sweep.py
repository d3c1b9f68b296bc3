"""``pptc sweep``: run a study's points, each an independent co-simulation in its own process.

Every point runs as a ``pptc run`` subprocess (pythonfmu runs all FMUs of a process in
one interpreter, so two co-simulations never share a process). The same point function,
:func:`run_point`, is used by the local executor (a thread pool whose threads wait on the
subprocesses) and by a Dask distributed cluster (``--scheduler ADDRESS``: the function is
shipped to the workers, which need this project installed and the study's files at the same
paths). A point that fails is recorded with its message; the study goes on. A point whose
``points/<id>/summary.json`` exists is not run again, unless it was interrupted.

Outputs in the study folder (``runs/<study name>/`` by default): ``points.csv`` (and
``points.parquet`` when pyarrow is installed) with the varied values and every summary
metric per point; ``funnel_<block>.png`` (a strip over one varied parameter, a map over two);
``max_bound_ratio_distribution.png``; ``points/<id>/`` with each point's summary.json.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import uuid
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

from .study import Point, Study

__all__ = ["run_point", "run_study", "find_max_step", "point_spec", "METRICS", "nominal_values"]

METRICS = ("status", "message", "exit_code", "t_end", "steps", "wall_s", "max_bound_ratio", "rms_e1_last_10s",
           "max_abs_v", "max_abs_aleph", "violation_time", "v_total_variation_per_s", "v_dominant_frequency_hz")


def _format(value) -> str:
    return "true" if value is True else "false" if value is False else repr(value)


def point_spec(study: Study, point: Point, out_dir: Path) -> dict:
    """Everything a worker needs to run one point (plain data, picklable)."""
    return {"id": point.id, "block": point.block, "coordinates": dict(point.coordinates),
            "parameters": dict(point.parameters), "step": point.step, "stop": study.stop, "order": study.order,
            "decimation": study.decimation, "keep_results": study.keep_results,
            "scenario": str(study.scenario_path), "out_dir": str(Path(out_dir) / "points" / point.id)}


def _finished(folder: Path) -> bool:
    done = folder / "summary.json"
    return done.is_file() and json.loads(done.read_text()).get("status") != "interrupted"


def run_point(spec: dict) -> dict:
    """Run one point as a ``pptc run`` subprocess and return its table row.

    The run writes into a folder of its own, renamed to ``points/<id>`` when it is complete, so
    that two runs of one point (a scheduler may start a task twice) never mix their files: the
    first complete one is kept. An interrupted point is run again.
    """
    out = Path(spec["out_dir"])
    if not _finished(out):
        work = out.with_name(f".{out.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}")
        cmd = [sys.executable, "-m", "pptc.cli", "run", spec["scenario"], "--out", str(work), "--quiet",
               "--no-figures", "--stop", repr(spec["stop"]), "--step", repr(spec["step"]), "--order", spec["order"],
               "--decimation", str(spec["decimation"])]
        for name, value in spec["parameters"].items():
            cmd += ["--set", f"{name}={_format(value)}"]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True)
            last_line = (proc.stderr.strip().splitlines() or [""])[-1]
            if proc.returncode in (130, -signal.SIGINT, -signal.SIGTERM) or last_line == "KeyboardInterrupt":
                # interrupted: record nothing, so that the point runs again next time
                return _row(spec, {"status": "interrupted", "message": "interrupted",
                                   "exit_code": proc.returncode})
            work.mkdir(parents=True, exist_ok=True)
            done = work / "summary.json"
            if done.is_file():
                summary = json.loads(done.read_text())
            else:                       # refused before running: record why, so that it is not run again
                lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
                summary = {"status": "error", "message": lines[-1] if lines else f"exit code {proc.returncode}"}
            summary["exit_code"] = proc.returncode
            if proc.returncode < 0:     # killed by a signal: keep what it said, for the record
                summary["stderr_tail"] = proc.stderr[-2000:]
            done.write_text(json.dumps(summary, indent=2))
            if not spec["keep_results"]:
                (work / "results.csv").unlink(missing_ok=True)
            if not _finished(out):
                if out.exists():
                    shutil.rmtree(out)  # an interrupted earlier run
                try:
                    work.rename(out)
                except OSError:         # another run of this point finished first: keep that one
                    pass
        finally:
            shutil.rmtree(work, ignore_errors=True)
    return _row(spec, json.loads((out / "summary.json").read_text()))


def _row(spec: dict, summary: dict) -> dict:
    """The table row of a point: its varied values and the summary's metrics."""
    row = {"point": spec["id"], "block": spec["block"], **spec["coordinates"],
           **{f"set {k}": v for k, v in spec["parameters"].items()}, "step": spec["step"]}
    row.update({k: summary.get(k) for k in METRICS})
    ratio = row.get("max_bound_ratio")
    row["funnel_held"] = row["status"] == "ok" and ratio is not None and ratio < 1.0
    return row


def nominal_values(study: Study, builtin_fmus=()):
    """``nominal(parameter)``: the base scenario's value, else the FMU's start value; the step for "step"."""
    from .master.fmu import load_model_description
    from .run import resolve_fmus
    from .scenario import load_scenario

    scenario = load_scenario(study.scenario_path, builtin_fmus)
    paths = resolve_fmus(scenario, log=lambda *_: None)
    by_name = {i.name: i for i in scenario.instances}
    cache = {}

    def nominal(parameter: str) -> float:
        if parameter == "step":
            return study.step
        inst, _, var = parameter.partition(".")
        if inst not in by_name:
            raise ValueError(f"unknown instance {inst!r} in {parameter!r}")
        if var in by_name[inst].parameters:
            return by_name[inst].parameters[var]
        if inst not in cache:
            cache[inst] = {v.name: v for v in load_model_description(paths[inst]).modelVariables}
        v = cache[inst].get(var)
        if v is None or v.start is None:
            raise ValueError(f"{parameter}: no such parameter with a start value, so no nominal value")
        return float(v.start)

    return nominal


def _execute(specs, workers: int, scheduler: str | None, progress):
    """Yield rows as points finish, with the local pool or a Dask cluster (same run_point)."""
    if scheduler:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed

        with Client(scheduler) as client:
            futures = client.map(run_point, specs, pure=False)
            for fut in dask_completed(futures):
                progress()
                yield fut.result()
        return
    pool = ThreadPoolExecutor(max_workers=max(1, workers))
    try:
        futures = [pool.submit(run_point, s) for s in specs]
        for fut in as_completed(futures):
            progress()
            yield fut.result()
    finally:
        # on Ctrl-C: points not started are dropped; running ones end (they get the signal too)
        pool.shutdown(wait=True, cancel_futures=True)


def run_study(study: Study, out_dir: Path, workers: int | None = None, scheduler: str | None = None,
              quiet: bool = False, builtin_fmus=(), figures: bool = True) -> list[dict]:
    """Run every point (skipping those done) and write the table and figures; returns the rows."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    points = study.points(nominal_values(study, builtin_fmus))
    specs = [point_spec(study, p, out_dir) for p in points]
    bar = None
    if not quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(specs), unit="point", desc=study.name)
    rows = {}
    try:
        for row in _execute(specs, workers or os.cpu_count() or 1, scheduler,
                            (lambda: bar.update(1)) if bar is not None else (lambda: None)):
            rows[row["point"]] = row
    finally:
        if bar is not None:
            bar.close()
    ordered = [rows[s["id"]] for s in specs if s["id"] in rows]
    write_table(out_dir, ordered)
    if figures:
        from .sweep_figures import write_sweep_figures

        write_sweep_figures(out_dir, study, ordered)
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


def find_max_step(study: Study, out_dir: Path, quiet: bool = False, log=print) -> dict:
    """Bisection (geometric) on the communication step between ``find_max_step.low`` and ``.high``.

    A step "keeps the funnel" when the run over the study's horizon ends ``ok`` with
    max_bound_ratio < 1. Assumes that this is monotone in the step (the loop can be chaotic
    near the boundary: the bracket is reported with the evaluations).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ms = study.max_step
    lo, hi, digits = ms["low"], ms["high"], ms["digits"]
    evaluations = []

    def holds(step):
        point = Point("max_step", {"step": step}, {}, step)
        point = Point(point.block, point.coordinates, {}, step, study.point_id(point))
        row = run_point(point_spec(study, point, out_dir))
        evaluations.append(row)
        if not quiet:
            log(f"  step {step:.6g}: {row['status']}, max |e1|/edge "
                f"{row['max_bound_ratio'] if row['max_bound_ratio'] is not None else '-'}")
        return row["funnel_held"]

    result = {"study": study.name, "scenario": str(study.scenario_path), "low": lo, "high": hi}
    if holds(hi):
        result.update(max_step=hi, bracket=[hi, None], note=f"the funnel holds up to the upper bound {hi}")
    else:
        a, b = lo, hi
        while b / a > 1 + 0.2 * 10 ** (1 - digits) and len(evaluations) < 40:
            mid = math.sqrt(a * b)
            if holds(mid):
                a = mid
            else:
                b = mid
        if a == lo and not holds(lo):
            result.update(max_step=None, bracket=[None, lo], note=f"the funnel breaks even at the lower bound {lo}")
        else:
            result.update(max_step=float(f"{a:.{digits}g}"), bracket=[a, b], note="")
    result["evaluations"] = [{"step": r["step"], "status": r["status"], "max_bound_ratio": r["max_bound_ratio"],
                              "funnel_held": r["funnel_held"]} for r in evaluations]
    (out_dir / "max_step.json").write_text(json.dumps(result, indent=2))
    write_table(out_dir, evaluations)
    return result
