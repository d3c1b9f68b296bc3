"""The Python API: run a scenario from a notebook or a script and get its results as arrays.

>>> import pptc
>>> r = pptc.run("scenarios/example1.toml", stop=5, set={"controller.k1": 40})   # doctest: +SKIP
>>> r.status, r.summary["max_bound_ratio"], r["controller.e1"][-1]               # doctest: +SKIP

It is built on :mod:`pptc.run` (``prepare_run``, ``choose_out_dir``, ``run_scenario``): the same
co-simulation as ``pptc run``, the same files (``results.csv`` read back exactly: floats are
written with the shortest representation that reads back to the same double).
"""

from __future__ import annotations

import csv
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["run", "load_run", "exit", "RunResult", "PptcError"]


class PptcError(ValueError):
    """Bad input (scenario, overrides, parameters, output folder): the one-line message ``pptc`` prints."""


class RunResult:
    """The outcome of one run.

    Attributes
    ----------
    status : str
        ``ok``, ``terminated``, ``bound_violated``, ``error`` or ``interrupted``.
    exit_code : int
        What ``pptc run`` would exit with (0, 2, 3, 4, 130).
    summary : dict
        ``summary.json``: the metrics (``max_bound_ratio``, ``rms_e1_last_10s`` ..., per loop under ``loops``).
    provenance : dict
        ``provenance.json`` (empty when the FMUs did not initialize).
    time : numpy.ndarray
        The recorded communication points.
    variables : dict
        ``"instance.variable"`` -> numpy array (float; a String variable as an array of str).
    out_dir : pathlib.Path or None
        The run folder, or None when the run went to a temporary folder (``out=None``).
    """

    def __init__(self, status, exit_code, summary, provenance, columns, out_dir):
        self.status, self.exit_code, self.summary, self.provenance = status, exit_code, summary, provenance
        self.time = columns.pop("time")
        self.variables = columns
        self.out_dir = out_dir

    @property
    def ok(self) -> bool:
        return self.exit_code == 0

    @property
    def names(self) -> list[str]:
        return list(self.variables)

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        try:
            return self.variables[name]
        except KeyError:
            from .master.names import hint

            raise KeyError(f"{name!r}: not recorded{hint(name, self.names)}") from None

    def __contains__(self, name) -> bool:
        return name == "time" or name in self.variables

    def to_dataframe(self):
        """A pandas DataFrame indexed by time, one column per recorded variable (needs pandas)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("to_dataframe() needs pandas: pip install pandas") from None
        return pd.DataFrame(self.variables, index=pd.Index(self.time, name="time"))

    @property
    def df(self):
        """:meth:`to_dataframe`."""
        return self.to_dataframe()

    def __repr__(self) -> str:
        s = self.summary
        ratio = s.get("max_bound_ratio")
        return (f"<RunResult {s.get('scenario')}: {self.status}, t_end = {s.get('t_end')}, "
                f"{len(self.time)} rows x {len(self.variables)} variables, max |e1|/edge = "
                f"{'-' if ratio is None else format(ratio, '.4g')}"
                f"{'' if self.out_dir is None else f', in {self.out_dir}'}>")


def read_results(path) -> dict:
    """``results.csv`` as ``{column: numpy array}`` (floats exactly as written; str for String columns)."""
    with open(path, encoding="utf-8", newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    columns = {}
    for j, name in enumerate(header):
        cells = [r[j] for r in body]
        try:
            columns[name] = np.array([float(c) for c in cells], dtype=float)
        except ValueError:
            columns[name] = np.array(cells, dtype=str)
    return columns


def load_run(run_dir) -> RunResult:
    """A run folder written before (by ``pptc run`` or :func:`run`) as a :class:`RunResult`."""
    from .run import EXIT_CODES

    run_dir = Path(run_dir)
    if not (run_dir / "results.csv").is_file() or not (run_dir / "summary.json").is_file():
        raise PptcError(f"{run_dir}: not a run folder (no results.csv and summary.json)")
    summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    prov_file = run_dir / "provenance.json"
    provenance = json.loads(prov_file.read_text(encoding="utf-8")) if prov_file.is_file() else {}
    code = 2 if summary.get("failed_at_initialization") else EXIT_CODES.get(summary.get("status"), 4)
    return RunResult(summary.get("status"), code, summary, provenance, read_results(run_dir / "results.csv"),
                     run_dir)


def run(scenario, *, stop=None, step=None, order=None, set=None, out=None, force=False, figures=None,
        decimation=None, log=None) -> RunResult:
    """Co-simulate a scenario in this process and return its results.

    Parameters
    ----------
    scenario : path-like or pptc.scenario.Scenario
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
    log : callable, optional
        Receives build messages (default: none).

    Returns
    -------
    RunResult
        Also for a run that failed (``status``, ``exit_code``, ``summary["message"]``).

    Raises
    ------
    PptcError
        For bad input, with the message ``pptc run`` would print.
    """
    from . import provenance
    from .build import VARIANTS
    from .master import ConfigurationError
    from .run import OutputError, choose_out_dir, prepare_run, release, run_scenario
    from .scenario import Scenario, ScenarioError, load_scenario

    try:
        sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, [v.name for v in VARIANTS])
        sc = sc.with_overrides(step=step, stop=stop, order=order, label="pptc.run", decimation=decimation,
                               decimation_key="decimation")
        if set:
            sc = sc.with_parameters(dict(set), label="set")
    except ScenarioError as exc:
        raise PptcError(str(exc)) from None
    try:
        prepared = prepare_run(sc, log or (lambda *_: None))
    except ConfigurationError as exc:
        raise PptcError(f"{sc.source}: {exc.where + ': ' if exc.where else ''}{exc}") from None
    temporary = out is None
    if temporary:
        out_dir = Path(tempfile.mkdtemp(prefix=f"pptc-{sc.name}-"))
    else:
        try:
            out_dir = choose_out_dir(sc, str(out), force)
        except OutputError as exc:
            raise PptcError(str(exc)) from None
    args = ", ".join([repr(str(scenario)) if not isinstance(scenario, Scenario) else "<Scenario>"]
                     + [f"{k}={v!r}" for k, v in (("stop", stop), ("step", step), ("order", order), ("set", set),
                                                 ("out", out), ("decimation", decimation)) if v is not None])
    provenance.set_command(f"pptc.run({args})")
    try:
        outcome = run_scenario(sc, out_dir, quiet=True, progress=False,
                               figures=(not temporary) if figures is None else figures, prepared=prepared)
        result = load_run(out_dir)
        result.status, result.exit_code, result.summary = outcome.status, outcome.exit_code, outcome.summary
    finally:
        provenance.set_command(None)
        if temporary:
            shutil.rmtree(out_dir, ignore_errors=True)
        else:
            release(out_dir)        # the folder's lock (pptc.run.choose_out_dir): the next run may take it
    if temporary:
        result.out_dir = None
    return result


def exit(code: int = 0) -> None:
    """Flush stdout and stderr, then leave the process at once with ``code`` (``os._exit``).

    For a script whose exit status matters (CI, a batch of runs): pythonfmu 0.7.0's binary stays
    loaded after its instances are freed (glibc does not unload a library with GNU unique symbols)
    and tears its interpreter state down from a destructor at process exit, which can abort the
    process after every result has been written (README, "Process exit with pythonfmu")."""
    import os
    import sys

    from .master.archive import finish_removals

    finish_removals()           # the extracted FMUs' folders (atexit does not run)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
