"""The Python API: run a scenario from a notebook or a script and get its results as arrays.

>>> import pptc
>>> r = pptc.run("scenarios/example1.toml", stop=5, set={"controller.k1": 40})   # doctest: +SKIP
>>> r.status, r.summary["max_bound_ratio"], r["controller.e1"][-1]               # doctest: +SKIP

The same co-simulation as ``pptc run`` (:mod:`pptc.runner`), the same files (``results.csv``
read back exactly: floats are written with the shortest representation that reads back to the
same double). Nothing here changes the process: no signal handler, no exit.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from pathlib import Path

from .config.tomlfile import time_limit_problem
from .errors import InputError, RunInterrupted, check_platform
from .report.results import RunResult, StudyResult, TuneResult, load_study, load_tune
from .results.runfolder import load_run as _load_run
from .runner import run_in_folder

__all__ = ["run", "sweep", "tune", "design", "load_run", "load_study", "load_tune", "RunResult", "StudyResult", "TuneResult"]


def _number(name: str, value):
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"must be a finite number, got {value!r}", key=name)
    return float(value)


def _check_arguments(scenario, stop, step, order, set, decimation, out, figures, log, time_limit) -> dict:
    """The keyword arguments of :func:`run`, checked: one :class:`~pptc.errors.InputError` naming the
    argument at fault."""
    from .config.scenario import Scenario

    if not isinstance(scenario, (str, os.PathLike, Scenario)):
        raise InputError(f"must be a path or a pptc.config.Scenario, got {type(scenario).__name__}", key="scenario")
    if order is not None and not isinstance(order, str):
        raise InputError(f"must be a string, got {order!r}", key="order")
    if set is not None and not hasattr(set, "items"):
        raise InputError(f"must be a mapping of 'instance.parameter' to a value, got {type(set).__name__}", key="set")
    if decimation is not None and (isinstance(decimation, bool) or not isinstance(decimation, int)):
        raise InputError(f"must be a positive integer, got {decimation!r}", key="decimation")
    if out is not None and not isinstance(out, (str, os.PathLike)):
        raise InputError(f"must be a path, got {type(out).__name__}", key="out")
    if figures is not None and not isinstance(figures, bool):
        raise InputError(f"must be True, False or None, got {figures!r}", key="figures")
    if log is not None and not callable(log):
        raise InputError(f"must be callable, got {type(log).__name__}", key="log")
    numbers = {"stop": _number("stop", stop), "step": _number("step", step),
               "time_limit": _number("time_limit", time_limit)}
    problem = time_limit_problem(numbers["time_limit"]) if numbers["time_limit"] is not None else None
    if problem:
        raise InputError(problem, key="time_limit")
    return numbers


def run(scenario, *, stop=None, step=None, order=None, set=None, out=None, force=False, figures=None,
        decimation=None, time_limit=None, log=None, report=None) -> RunResult:
    """Co-simulate a scenario in this process and return its results.

    Parameters
    ----------
    scenario : path-like or pptc.config.Scenario
        A scenario file, or a scenario already loaded.
    stop, step, order : optional
        As ``--stop``, ``--step``, ``--order``.
    set : dict, optional
        ``{"instance.parameter": value}``, as ``--set``.
    out : path-like, optional
        The run folder (refused if it holds a run, unless ``force``). None: a temporary folder,
        removed once the results are read (``result.out_dir`` is then None).
    figures : bool, optional
        Draw the PNG figures (default: only when ``out`` is given).
    report : bool, optional
        Write report.html (default: with ``out``); if it fails, ``result.report_problem`` says why.
    decimation : int, optional
        As ``--decimation``.
    time_limit : float, optional
        Seconds of wall time, as ``--time-limit``: the run stops there and the result says
        ``timed_out`` (an FMU call that does not return is left after 3 more seconds).
    log : callable, optional
        Receives build messages (default: none).

    Returns
    -------
    RunResult
        Also for a run that failed (``status``, ``exit_code``, ``summary["message"]``).

    Raises
    ------
    pptc.errors.InputError
        For bad input (a scenario, an argument, the output folder), with ``pptc run``'s message.
    pptc.errors.UnsupportedEnvironmentError
        Not Linux x86-64, or a pythonfmu binary pptc does not know (not a ``ValueError``).
    pptc.errors.RunInterrupted
        A ``KeyboardInterrupt``: Ctrl-C during the run, raised once the rows are flushed and the
        summary says ``interrupted``; its ``result`` holds what was computed.
    """
    check_platform()
    numbers = _check_arguments(scenario, stop, step, order, set, decimation, out, figures, log, time_limit)
    sc = _scenario(scenario, numbers, order, decimation, set)
    temporary = out is None
    folder = Path(tempfile.mkdtemp(prefix=f"pptc-{sc.name}-")) if temporary else out
    try:
        outcome = run_in_folder(sc, folder, force, log=log, quiet=True, progress=False,
                                figures=(not temporary) if figures is None else figures,
                                time_limit=numbers["time_limit"], command=_call_text(scenario, stop=stop, step=step,
                                order=order, set=set, out=out, decimation=decimation, time_limit=time_limit))
        result = _result(outcome, (not temporary) if report is None else report)
    finally:
        if temporary:
            shutil.rmtree(folder, ignore_errors=True)
    result.out_dir = None if temporary else result.out_dir
    if outcome.interrupted is not None:
        raise RunInterrupted(result) from None
    return result


def _result(outcome, report: bool) -> RunResult:
    """The run's folder read back, with the outcome's status, and its report written (``report``)."""
    result = RunResult.of(_load_run(outcome.out_dir))
    result.status, result.exit_code, result.summary = outcome.status, outcome.exit_code, outcome.summary
    if outcome.interrupted is None:
        result.report_problem = _report(outcome.out_dir, report)
    return result


def _scenario(scenario, numbers: dict, order, decimation, values):
    """The scenario to run: loaded (unless given loaded), with the overrides applied and checked."""
    from .fmubuild import BUILTIN_NAMES
    from .config.scenario import Scenario, load_scenario

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, BUILTIN_NAMES)
    if isinstance(scenario, Scenario):
        _check_loaded(scenario)
    sc = sc.with_overrides(step=numbers["step"], stop=numbers["stop"], order=order, label="pptc.run",
                           decimation=decimation, decimation_key="decimation")
    return sc.with_parameters(dict(values), label="set") if values else sc


def _check_loaded(sc) -> None:
    """What a Scenario changed with ``dataclasses.replace`` may have lost: the checks the loader made
    of its name (it names a folder), decimation and FMI versions (the experiment is checked again by
    ``with_overrides``)."""
    from .fmubuild import FMI_VERSIONS
    from .config import tomlfile

    tomlfile.plain_name("pptc.run", "scenario.name", sc.name)
    tomlfile.check_decimation("pptc.run", "scenario.decimation", sc.decimation)
    for where, fmi in [("scenario.fmi", sc.fmi)] + [(f"scenario.instances[{i}].fmi", inst.fmi)
                                                     for i, inst in enumerate(sc.instances)]:
        if isinstance(fmi, bool) or fmi not in FMI_VERSIONS:
            raise InputError(f"must be one of {', '.join(map(str, FMI_VERSIONS))}, got {fmi!r}", key=where)


def _call_text(scenario, **kwargs) -> str:
    """The call, as provenance.json records it."""
    first = "<Scenario>" if not isinstance(scenario, (str, os.PathLike)) else repr(str(scenario))
    return f"pptc.run({', '.join([first] + [f'{k}={v!r}' for k, v in kwargs.items() if v is not None])})"


def _folder(out, name: str):
    """``out``, made (or a new temporary folder for ``None``), and whether it is temporary."""
    if out is None:
        return Path(tempfile.mkdtemp(prefix=f"pptc-{name}-")), True
    if not isinstance(out, (str, os.PathLike)):
        raise InputError(f"must be a path, got {type(out).__name__}", key="out")
    folder = Path(out)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        from .errors import OutputError

        raise OutputError(f"cannot write to the folder: {exc.strerror or exc}", folder) from None
    return folder, False


def _count(name: str, value, top: int):
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= top:
        raise InputError(f"must be an integer in 1..{top}, got {value!r}", key=name)
    return value


def _flag(name: str, value) -> None:
    if value is not None and not isinstance(value, bool):
        raise InputError(f"must be True, False or None, got {value!r}", key=name)


def _report(folder: Path, wanted) -> str | None:
    """Write report.html (unless ``wanted`` is False); its problem in one line, or None."""
    if wanted is False:
        return None
    from .report import try_write_report

    return try_write_report(folder)[1]


def sweep(study, *, out=None, workers=None, scheduler=None, find_max_step=False, engine=None, figures=None,
          report=None, time_limit=None) -> StudyResult:
    """Run a study's points (or scan for the safe step) in this process, as ``pptc sweep`` does.

    Parameters
    ----------
    study : path-like
        A study file.
    out : path-like, optional
        The study folder (points done there are not run again). None: a temporary folder, removed
        once the table is read (``result.out_dir`` is then None).
    workers, scheduler, find_max_step, engine, time_limit : optional
        As ``--workers``, ``--scheduler``, ``--find-max-step``, ``--engine`` (``"fmu"``, ``"batch"``),
        ``--time-limit``.
    figures, report : bool, optional
        The study's PNG figures and report.html (default: only with ``out``).

    Returns
    -------
    StudyResult
        ``columns`` (points.csv as numpy arrays), ``rows``, ``scan`` (max_step.json), ``to_pandas()``.

    Raises
    ------
    pptc.errors.InputError
        Bad input (the study file, a parameter its FMU does not have, an argument), before anything runs.
    pptc.errors.StudyFailedError
        Every point failed (the table is written).
    KeyboardInterrupt
        Ctrl-C: the points done are kept in ``out`` (the FMU engine's ``points/<id>/``; the batch
        engine's finished chunks in points.csv); the same call goes on where it stopped.
    """
    from dataclasses import replace

    from .config.study import load_study as read_study
    from .fmubuild import BUILTIN_NAMES
    from .studies.check import check_parameters

    check_platform()
    limit = _check_sweep(study, workers, scheduler, find_max_step, engine, figures, report, time_limit)
    spec = read_study(study, BUILTIN_NAMES)
    spec = replace(spec, time_limit=limit) if limit is not None else spec
    known = check_parameters(spec, BUILTIN_NAMES)
    folder, temporary = _folder(out, spec.name)
    try:
        done = _sweep_into(spec, folder, known, workers, scheduler, bool(find_max_step), engine,
                           (not temporary) if figures is None else figures)
        done.report_problem = None if temporary and report is None else _report(folder, report)
    finally:
        if temporary:
            shutil.rmtree(folder, ignore_errors=True)
    if temporary:
        done.out_dir = None
    return done


def _seconds(name: str, value):
    """A time limit in seconds (``time_limit``, ``seconds``), checked, or None."""
    limit = _number(name, value)
    problem = time_limit_problem(limit) if limit is not None else None
    if problem:
        raise InputError(problem, key=name)
    return limit


def _check_sweep(study, workers, scheduler, find_max_step, engine, figures, report, time_limit):
    """The arguments of :func:`sweep`, checked (one InputError naming the argument); the time limit."""
    if not isinstance(study, (str, os.PathLike)):
        raise InputError(f"must be a path, got {type(study).__name__}", key="study")
    _count("workers", workers, 1024)
    for name, value in (("figures", figures), ("report", report), ("find_max_step", find_max_step)):
        _flag(name, value)
    if engine not in (None, "fmu", "batch"):
        raise InputError(f"must be 'fmu' or 'batch', got {engine!r}", key="engine")
    if scheduler is not None and not isinstance(scheduler, str):
        raise InputError(f"must be an address (str), got {type(scheduler).__name__}", key="scheduler")
    return _seconds("time_limit", time_limit)


def _sweep_into(spec, folder: Path, known, workers, scheduler, scan: bool, engine, figures: bool) -> StudyResult:
    from .report.results import load_study
    from .studies.max_step import find_max_step
    from .studies.sweep import run_study

    notes: list[str] = []
    if scan:
        result = find_max_step(spec, folder, quiet=True, log=notes.append, workers=workers, scheduler=scheduler,
                               figures=figures, known=known)
        rows, ran_on = result["evaluations"], "fmu"
    else:
        ran = run_study(spec, folder, workers=workers, scheduler=scheduler, quiet=True, figures=figures,
                        known=known, engine=engine, say=notes.append)
        rows, ran_on = ran.rows, ran.engine
    if rows and all(r["status"] in ("error", "timed_out", "write_failed") for r in rows):
        from .errors import StudyFailedError

        first = " ".join(str(rows[0].get("message") or rows[0]["status"]).split())
        raise StudyFailedError(f"all {len(rows)} points failed, none gave a result (the first: {first})", spec.source)
    table = load_study(folder, ran_on, notes)
    table.name = spec.name
    return table


def tune(tuning, *, out=None, workers=None, evaluations=None, seconds=None, check=True, figures=None,
         report=None) -> TuneResult:
    """Find a design's gains (and check it through the FMUs) in this process, as ``pptc tune`` does.

    Parameters
    ----------
    tuning : path-like
        A tuning file.
    out : path-like, optional
        The tune folder. None: a temporary folder, removed once the results are read.
    workers, evaluations, seconds : optional
        As ``--workers`` (default: the number of cores), ``--evaluations``, ``--seconds``.
    check : bool
        Check the tuned design through the FMUs and on fresh draws (``--no-check``: False).
    figures, report : bool, optional
        convergence.png and the checks' figures, report.html (default: only with ``out``).

    Returns
    -------
    TuneResult
        ``best``, ``objective``, ``holds``, ``summary`` (tune.json), ``designs`` (designs.csv as numpy
        arrays), ``exit_code`` (``pptc tune``'s), ``to_pandas()``.

    Raises
    ------
    pptc.errors.InputError
        Bad input (the tuning file, an argument), before anything runs.
    KeyboardInterrupt
        Ctrl-C: nothing of the search is kept (the same seed gives the same result again).
    """
    from .config.tune import load_tune as read_tune
    from .fmubuild import BUILTIN_NAMES
    from .report.results import load_tune
    from .studies.tune import check_tune
    from .studies.tune_run import run_tune

    check_platform()
    if not isinstance(tuning, (str, os.PathLike)):
        raise InputError(f"must be a path, got {type(tuning).__name__}", key="tuning")
    _count("workers", workers, 1024)
    _count("evaluations", evaluations, 1_000_000)
    for name, value in (("figures", figures), ("report", report), ("check", check)):
        _flag(name, value)
    limit = _seconds("seconds", seconds)
    ctx = check_tune(read_tune(tuning, BUILTIN_NAMES), BUILTIN_NAMES)
    folder, temporary = _folder(out, ctx.tune.name)
    try:
        done = run_tune(ctx, folder, workers or os.cpu_count() or 1, f"pptc.tune({str(tuning)!r})", None,
                        check=check is not False, figures=(not temporary) if figures is None else figures,
                        evaluations=evaluations, seconds=limit)
        result = load_tune(folder, done.exit_code)
        result.name = ctx.tune.name
        result.report_problem = None if temporary and report is None else _report(folder, report)
    finally:
        if temporary:
            shutil.rmtree(folder, ignore_errors=True)
    if temporary:
        result.out_dir = None
    return result


def load_run(run_dir) -> RunResult:
    """A run folder written before (by ``pptc run`` or :func:`run`) as a :class:`RunResult`
    (:func:`pptc.results.load_run`; shown in Jupyter)."""
    return RunResult.of(_load_run(run_dir))


def design(plant, out, *, set=None, stop=20.0, draws=16, seed=1, workers=None, force=False, log=None):
    """A starting design for the plant description ``plant``, written as the scenario ``out``, as
    ``pptc design`` does (docs/design.md); returns a :class:`pptc.designer.DesignResult` (``held`` of
    ``points`` in the search, ``fresh_held`` of ``fresh`` in the fresh check, ``parameters``, ``step``).

    ``set``: controller parameters, ``{"w2": 0.04}`` or ``{"controller.w2": 0.04}``; ``log``: a function
    of one line (default: nothing printed). Raises :class:`pptc.errors.PptcError` for bad input.
    """
    from .designer import design as _design

    settings = {}
    for name, value in dict(set or {}).items():
        instance, dot, parameter = str(name).partition(".")
        if dot and instance != "controller":
            raise InputError(f"set: {name!r}: a design takes controller parameters")
        settings[parameter if dot else instance] = value
    out = Path(out)
    if out.exists() and not force:
        raise InputError(f"out: {out} exists (force=True replaces it)")
    _count("draws", draws, 256)
    _count("workers", workers, 256)
    return _design(plant, out, settings, stop=_number("stop", stop), draws=draws, seed=seed, workers=workers,
                   log=log or (lambda *_: None))
