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
from .results.runfolder import RunResult, load_run
from .runner import run_in_folder

__all__ = ["run", "load_run", "RunResult"]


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
        decimation=None, time_limit=None, log=None) -> RunResult:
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
        result = load_run(outcome.out_dir)
        result.status, result.exit_code, result.summary = outcome.status, outcome.exit_code, outcome.summary
    finally:
        if temporary:
            shutil.rmtree(folder, ignore_errors=True)
    if temporary:
        result.out_dir = None
    if outcome.interrupted is not None:
        raise RunInterrupted(result) from None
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
