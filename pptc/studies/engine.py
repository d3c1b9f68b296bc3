"""``pptc sweep``: run a study's points, each an independent co-simulation in its own process.

Every point runs as ``pptc run`` in a process of its own (pythonfmu runs all FMUs of a process in
one interpreter, so two co-simulations never run in one process at the same time). The same point
function, :func:`run_point`, is used by the local executor (a thread pool whose threads each keep
a worker process that runs its points one after the other, fresh FMU instances for each, and is
replaced after a point that failed: :mod:`pptc.studies.worker`) and by a Dask distributed cluster
(a subprocess per point there) (``--scheduler ADDRESS``: the function is
shipped to the workers, which need this project installed and the study's files at the same
paths). A point that fails is recorded with its message; the study goes on. A point whose
``points/<id>/summary.json`` exists is not run again, unless it was interrupted.

Outputs in the study folder (``runs/<study name>/`` by default): ``points.csv`` (and
``points.parquet`` when pyarrow is installed) with the varied values and every summary
metric per point; ``funnel_<block>.png`` (a strip over one varied parameter, a map over two);
``max_bound_ratio_distribution.png``; ``points/<id>/`` with each point's summary.json. With
``--find-max-step`` (:func:`find_max_step`): ``max_step.json`` and ``points.csv`` of the steps tried.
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
import threading
import uuid
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

from ..config.study import Point, Study
from ..errors import InputError
from ..results.summary import SWEEP_COLUMNS, sweep_values

__all__ = ["run_point", "run_study", "find_max_step", "scan_max_step", "max_step_grid", "refinement_steps",
           "point_spec", "METRICS", "nominal_values"]

METRICS = SWEEP_COLUMNS         # the columns taken from each point's summary.json (pptc.summary)


def _format(value) -> str:
    return "true" if value is True else "false" if value is False else repr(value)


def point_spec(study: Study, point: Point, out_dir: Path) -> dict:
    """Everything a worker needs to run one point (plain data, picklable)."""
    return {"id": point.id, "block": point.block, "coordinates": dict(point.coordinates),
            "parameters": dict(point.parameters), "step": point.step, "stop": study.stop, "order": study.order,
            "decimation": study.decimation, "keep_results": study.keep_results,
            "scenario": str(study.scenario_path), "out_dir": str(Path(out_dir) / "points" / point.id),
            "time_limit": study.time_limit}


def _read_summary(folder: Path):
    """A point's summary.json, or None when it is missing, truncated or not a summary."""
    try:
        data = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("status"), str) else None


def _finished(folder: Path) -> bool:
    """Done, and not to be run again: a readable summary of a run that was not interrupted (a
    truncated or unreadable one, left by a process that died, means: run it again)."""
    summary = _read_summary(folder)
    return summary is not None and summary.get("status") != "interrupted"


#: the ``pptc run`` processes of this process's points, signalled on Ctrl-C
_CHILDREN: set = set()
_CHILDREN_LOCK = __import__("threading").Lock()
#: seconds beyond a point's time limit before its process is killed (its own limit ends it first)
KILL_MARGIN_S = 30.0


def stop_children(sig=signal.SIGINT) -> None:
    """Send ``sig`` to every running point process of this process (they stop within seconds)."""
    with _CHILDREN_LOCK:
        procs = list(_CHILDREN)
    for proc in procs:
        try:
            proc.send_signal(sig)
        except OSError:
            pass


def clean_stale(points_dir: Path) -> int:
    """Remove the temporary point folders (``.<id>.<pid>.<tag>``) of processes no longer alive."""
    removed = 0
    try:
        entries = list(Path(points_dir).iterdir())
    except OSError:
        return 0
    for entry in entries:
        parts = entry.name.split(".")
        if len(parts) == 4 and parts[0] == "" and parts[2].isdigit() and entry.is_dir():
            pid = int(parts[2])
            try:
                os.kill(pid, 0)
                alive = True
            except ProcessLookupError:
                alive = False
            except OSError:
                alive = True
            if not alive:
                shutil.rmtree(entry, ignore_errors=True)
                removed += 1
    return removed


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
        limit = spec.get("time_limit")
        if limit is not None:
            cmd += ["--time-limit", repr(limit)]
        try:
            proc = _run_cli(cmd, None if limit is None else limit + KILL_MARGIN_S)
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
            if proc.returncode == -signal.SIGKILL and getattr(proc, "timed_out", False):
                summary.update(status="timed_out", message=f"killed: still running {KILL_MARGIN_S:g} s after "
                                                           f"its time limit of {limit:g} s")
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
    summary = _read_summary(out)
    if summary is None:
        summary = {"status": "error", "message": f"{out}/summary.json: unreadable"}
    return _row(spec, summary)


def _run_child(cmd, timeout):
    """``subprocess.run(cmd, capture_output=True, text=True)``, registered for Ctrl-C, killed after
    ``timeout`` seconds (``timed_out`` set on the result)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    with _CHILDREN_LOCK:
        _CHILDREN.add(proc)
    timed_out = False
    try:
        try:
            stdout, stderr = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            timed_out = True
            proc.kill()
            stdout, stderr = proc.communicate()
    finally:
        with _CHILDREN_LOCK:
            _CHILDREN.discard(proc)
    result = subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr)
    result.timed_out = timed_out
    return result


_local = threading.local()      # a local pool's thread: its pptc.sweep_worker.Worker


def _run_cli(cmd: list, timeout: float | None = None):
    """``cmd`` (``python -m pptc.cli ...``) in this thread's worker process, which runs many points
    (see :mod:`pptc.studies.worker`), or as a subprocess of its own: on a Dask worker, and for a
    point with a time limit (a subprocess can be killed after ``timeout`` seconds; a worker is shared)."""
    worker = getattr(_local, "worker", None)
    if worker is None or timeout is not None:
        return _run_child(cmd, timeout)
    return worker.run(cmd[3:])


def _row(spec: dict, summary: dict) -> dict:
    """The table row of a point: its varied values and the summary's metrics."""
    row = {"point": spec["id"], "block": spec["block"], **spec["coordinates"],
           **{f"set {k}": v for k, v in spec["parameters"].items()}, "step": spec["step"]}
    row.update(sweep_values(summary))
    ratio = row.get("max_bound_ratio")
    row["funnel_held"] = row["status"] == "ok" and ratio is not None and ratio < 1.0
    return row


def nominal_values(study: Study, builtin_fmus=()):
    """``nominal(parameter)``: the base scenario's value, else the FMU's start value; the step for "step"."""
    from ..config.scenario import load_scenario
    from ..master.fmu import load_model_description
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


def _execute(specs, workers: int, scheduler: str | None, progress, ending: list | None = None):
    """Yield rows as points finish, with the local pool or a Dask cluster (same run_point).

    ``ending``: a list to which the local worker processes are added when they are told to end,
    without waiting for them (the caller reaps them: :func:`pptc.studies.worker.reap`); without
    it they are waited for here."""
    if scheduler:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed

        try:
            client = Client(scheduler, timeout=10)
        except (OSError, TimeoutError) as exc:
            raise InputError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({exc})") from None
        with client:
            futures = client.map(run_point, specs, pure=False)
            for fut in dask_completed(futures):
                progress()
                yield fut.result()
        return
    from .worker import Worker

    started = []

    def start_worker():
        _local.worker = Worker()
        started.append(_local.worker)

    pool = ThreadPoolExecutor(max_workers=max(1, workers), initializer=start_worker)
    futures = []
    try:
        futures = [pool.submit(run_point, s) for s in specs]
        for fut in as_completed(futures):
            progress()
            yield fut.result()
    except BaseException:
        # on Ctrl-C: points not started are dropped; running ones are told to stop (they end
        # within seconds, keeping what they computed)
        for fut in futures:
            fut.cancel()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        for worker in started:
            proc = worker.close(wait=ending is None)
            if ending is not None:
                ending.append(proc)


def run_study(study: Study, out_dir: Path, workers: int | None = None, scheduler: str | None = None,
              quiet: bool = False, builtin_fmus=(), figures: bool = True) -> list[dict]:
    """Run every point (skipping those done) and write the table and figures; returns the rows."""
    from .worker import reap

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
            for row in _execute(specs, workers or os.cpu_count() or 1, scheduler,
                                (lambda: bar.update(1)) if bar is not None else (lambda: None), ending):
                rows[row["point"]] = row
        finally:
            if bar is not None:
                bar.close()
        ordered = [rows[s["id"]] for s in specs if s["id"] in rows]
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


def _tried(step: float) -> float:
    """A step as tried and reported: 4 significant digits (so that the number shown is the number run)."""
    return float(f"{step:.4g}")


def max_step_grid(low: float, high: float, ratio: float) -> list[float]:
    """The scan's geometric grid: ``low``, ``low * ratio``, ``low * ratio**2``, ... up to ``high``.

    Parameters
    ----------
    low, high : float
        The first and the last step of the grid (s); both are tried as given.
    ratio : float
        The grid's density: each step is ``ratio`` times the one below (the last interval, up to
        ``high``, may be shorter). Inner steps are rounded to 4 significant digits.

    Returns
    -------
    list of float
        Increasing, without repeats.
    """
    steps, k = [low], 1
    while low * ratio ** k < high * (1 - 1e-9):
        steps.append(_tried(low * ratio ** k))
        k += 1
    steps.append(high)
    return sorted(set(steps))


def refinement_steps(safe: float, failing: float, resolution: float) -> list[float]:
    """The steps strictly between ``safe`` and ``failing``, geometrically at most ``resolution`` apart.

    Parameters
    ----------
    safe, failing : float
        The last grid step that kept the funnel and the first one above it that did not.
    resolution : float
        The largest relative gap between two neighbouring tried steps (0.01: 1 %), counting the
        rounding to 4 significant digits (at most 0.05 % each).

    Returns
    -------
    list of float
        Increasing; empty when ``failing / safe <= 1 + resolution`` already.
    """
    per = (1.0 + resolution) / 1.001            # room for the rounding of both neighbours
    n = math.ceil(math.log(failing / safe) / math.log(per) - 1e-12)
    steps = {_tried(safe * (failing / safe) ** (j / n)) for j in range(1, n)}
    return sorted(h for h in steps if safe < h < failing)


def scan_max_step(evaluate, low: float, high: float, ratio: float = 1.25, resolution: float = 0.01) -> dict:
    """Find the safe step by a scan: a geometric grid, then a refinement below its first failure.

    1. Every step of :func:`max_step_grid` (``low`` to ``high``, ``ratio`` apart) is tried.
    2. Between the last grid step that kept the funnel with every grid step below it too, and the
       first grid step that did not, every step of :func:`refinement_steps` (at most
       ``resolution`` apart) is tried.

    The safe step is the largest tried step such that every tried step at or below it kept the
    funnel: a refinement step that fails lowers it, a failing step is never reported. Nothing is
    assumed about the steps above the smallest failing one (the loop can be chaotic there):
    those that kept the funnel are listed as the chaotic band, and are not safe. The safe step is
    within ``resolution`` of the smallest failing step; the steps below the refined interval are
    checked at the grid's density only.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(steps) -> rows``: runs the given steps (a list of floats) and returns one row
        (dict) per step, with at least ``"step"`` (the float given) and ``"funnel_held"`` (bool);
        the row is kept in the result's evaluations. May run the steps in any order or in parallel.
    low, high : float
        The scan's range (s), ``0 < low < high``.
    ratio : float, optional
        The grid's density, > 1.
    resolution : float, optional
        The refinement's largest relative gap.

    Returns
    -------
    dict
        ``safe_step`` (None if ``low`` fails), ``smallest_failing_step`` (None if every step
        tried keeps the funnel), ``chaotic_band`` (the tried steps above the smallest failing one
        that kept the funnel, increasing), ``gap`` (smallest failing / safe - 1), ``runs`` (the
        number of steps tried), ``note``, and ``evaluations`` (every row, by increasing step,
        with ``"phase"``: ``"grid"`` or ``"refine"``).
    """
    rows: dict[float, dict] = {}

    def run(steps, phase):
        todo = [h for h in steps if h not in rows]
        for row in evaluate(todo):
            rows[row["step"]] = {**row, "phase": phase}
        missing = [h for h in todo if h not in rows]
        if missing:
            raise ValueError(f"the evaluator returned no row for the steps {missing}")

    grid = max_step_grid(low, high, ratio)
    run(grid, "grid")
    first_fail = next((i for i, h in enumerate(grid) if not rows[h]["funnel_held"]), None)
    if first_fail:                              # not None, not the lowest step
        run(refinement_steps(grid[first_fail - 1], grid[first_fail], resolution), "refine")
    tried = sorted(rows)
    safe = failing = None
    for h in tried:
        if not rows[h]["funnel_held"]:
            failing = h
            break
        safe = h
    band = [h for h in tried if failing is not None and h > failing and rows[h]["funnel_held"]]
    if safe is None:
        note = f"the funnel breaks even at the lowest step tried, {low:g} s: lower find_max_step.low"
    elif failing is None:
        note = f"the funnel holds at every step tried, up to find_max_step.high = {high:g} s"
    else:
        note = ""
    return {"safe_step": safe, "smallest_failing_step": failing, "chaotic_band": band,
            "gap": failing / safe - 1 if safe is not None and failing is not None else None,
            "runs": len(tried), "note": note, "evaluations": [rows[h] for h in tried]}


def find_max_step(study: Study, out_dir: Path, quiet: bool = False, log=print, workers: int | None = None,
                  scheduler: str | None = None, evaluate=None) -> dict:
    """The largest communication step that keeps the funnel, checked: :func:`scan_max_step`.

    A step "keeps the funnel" when the run over the study's horizon ends ``ok`` with
    max_bound_ratio < 1. Each step tried is a point of the study (its id from the step), run by
    :func:`run_point` on the local pool (``workers``) or a Dask cluster (``scheduler``); a
    point already done in ``out_dir`` is not run again. Writes ``max_step.json`` (the result and
    every evaluation) and ``points.csv`` (the evaluations' rows).

    Parameters
    ----------
    study : Study
        Its ``max_step`` (``[find_max_step]``: low, high, ratio, resolution) sets the scan.
    out_dir : Path
        The study folder.
    quiet : bool, optional
        No line per evaluation.
    log : callable, optional
        Where the lines go.
    workers : int, optional
        Local worker processes (default: the number of cores).
    scheduler : str, optional
        A Dask scheduler's address, instead of the local pool.
    evaluate : callable, optional
        ``evaluate(steps) -> rows``, instead of running the points (for tests; see
        :func:`scan_max_step`).

    Returns
    -------
    dict
        What :func:`scan_max_step` returns, with the study, the scan's settings and ``reused``
        (the points found already done).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ms = study.max_step
    reused = 0

    def report(row):
        if not quiet:
            ratio, when = row.get("max_bound_ratio"), row.get("violation_time")
            log(f"  step {row['step']:.4g}: {row.get('status')}, max |e1|/edge "
                f"{'-' if ratio is None else f'{ratio:.3g}'}" + (f" (left at t = {when:g} s)" if when else ""))

    def run_points(steps):
        nonlocal reused
        specs = []
        for step in steps:
            point = Point("max_step", {"step": step}, {}, step)
            specs.append(point_spec(study, Point(point.block, point.coordinates, {}, step,
                                                 study.point_id(point)), out_dir))
        reused += sum(_finished(Path(s["out_dir"])) for s in specs)
        rows = []
        for row in _execute(specs, workers or os.cpu_count() or 1, scheduler, lambda: None):
            if row["status"] == "interrupted":
                raise KeyboardInterrupt
            report(row)
            rows.append(row)
        return rows

    def injected(steps):
        rows = evaluate(steps)
        for row in rows:
            report(row)
        return rows

    scan = scan_max_step(injected if evaluate else run_points, ms["low"], ms["high"], ms["ratio"], ms["resolution"])
    keep = ("step", "phase", "status", "max_bound_ratio", "violation_time", "funnel_held")
    result = {"study": study.name, "scenario": str(study.scenario_path), "stop": study.stop, **ms,
              **{k: v for k, v in scan.items() if k != "evaluations"}, "reused": reused,
              "evaluations": [{k: r.get(k) for k in keep} for r in scan["evaluations"]]}
    (out_dir / "max_step.json").write_text(json.dumps(result, indent=2))
    write_table(out_dir, scan["evaluations"])
    return result
