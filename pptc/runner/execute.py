"""``pptc run``: co-simulate a scenario and write results, summary and figures.

Exit codes (:data:`pptc.errors.EXIT_CODES`): 0 ok (also ``terminated``: an FMU asked to end the
simulation early, the last row recorded at its fmi2LastSuccessfulTime); 2 bad input (scenario,
options, output folder, or a parameter value an FMU refuses at initialization); 3 the prescribed
bound was violated; 4 an FMU failed otherwise (or a connected variable became NaN or infinite);
5 results.csv or summary.json could not be written; 6 the run's time limit was reached;
130 interrupted (Ctrl-C, or SIGTERM to the ``pptc`` command: the run stops at the next
communication point, keeps its rows and frees the FMUs; an FMU call that does not return within
:data:`~pptc.runner.stopping.GRACE_S` seconds is left, with the rows and the summary written:
:mod:`pptc.runner.stopping`). Whatever was computed is kept:
``results.csv`` is written as the run goes (:mod:`pptc.results.writer`) and ``summary.json`` is always
written, atomically, when the disk allows (:mod:`pptc.results.summary`).

What a row of ``results.csv`` holds (one row per recorded communication point
t_k = start + k h):

- Gauss-Seidel: the values after the exchange at t_k - x(t_k), v_k computed from
  them, aleph after its jump to v_k, e1(t_k).
- Jacobi: each FMU's outputs at t_k as left by the step to t_k, computed from the
  inputs it received at t_{k-1}: x(t_k), v computed from x(t_{k-1}) (at time t_k, with
  the weights of t_k), aleph for the v it held over the last step; inputs as set at t_k.

Memory does not grow with the horizon: rows go to disk as they are computed and the metrics
are streamed (:mod:`pptc.results.metrics`); the columns the figures and the spectrum of v need are kept by
the writer up to a budget (:data:`pptc.results.writer.KEEP_VALUES`), past which they are read back from
results.csv after the run.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from ..config.scenario import Scenario
from ..errors import FmuCallError, InputError, ResultsWriteError
from ..master import Experiment
from ..results.provenance import scenario_toml, write_provenance
from ..results.summary import RunSummary
from ..results.writer import ResultsWriter
from .deathwatch import DeathWatch
from .observer import Observer
from .outcome import RunOutcome, analysis_columns, analysis_names, finish_summary, write_summary
from .outdir import choose_out_dir, release
from .prepare import PreparedRun, prepare_run
from .stopping import GRACE_S, LoopThread, StopToken

__all__ = ["run_scenario", "run_in_folder"]

NO_FIGURES = ("interrupted", "write_failed", "timed_out")
"""Statuses after which no figures are drawn."""


def _progress_bar(scenario, n_steps, quiet, progress):
    if quiet or not (sys.stderr.isatty() if progress is None else progress):
        return None
    from tqdm import tqdm

    return tqdm(total=n_steps, unit="step", unit_scale=True, desc=scenario.name, leave=False, mininterval=0.3)


def _start_drawing():
    """The child process that draws the figures (:class:`pptc.figures.drawing_child.DrawingChild`),
    started now: it imports matplotlib while the run goes on."""
    from ..figures.drawing_child import DrawingChild

    return DrawingChild()


def _draw(out_dir, columns, scenario, violation_time, drawer):
    from ..figures.run_figures import write_figures

    if drawer is not None:
        return drawer.draw(out_dir, columns, scenario.analysis, violation_time)
    return write_figures(out_dir, columns, scenario.analysis, violation_time)


def _cosimulation(prepared: PreparedRun, experiment, observer, out_dir, command, state: dict, warn=None):
    """What the loop thread runs: the instances' whole life, from instantiation to freeing; the
    warnings go to ``warn`` once the FMUs are initialized (a run refused there says only why)."""
    sim, scenario = prepared.sim, prepared.scenario

    def cosimulate():
        try:
            with sim:                   # instances are terminated and freed when this block is left
                sim.initialize(experiment)
                write_provenance(out_dir, scenario, sim, command)    # scenario as run, parameters, versions
                for line in prepared.warnings if warn is not None else ():
                    warn(line)
                sim.run(experiment, observer)
        except FmuCallError as exc:
            state["failure"] = exc
    return cosimulate


def _close_writer(writer: ResultsWriter, observer: Observer) -> None:
    """Stop the flush thread, write the last rows, close results.csv; a write error becomes the observer's."""
    writer.stop_flushing()
    try:
        writer.flush()
    except ResultsWriteError as exc:
        observer.write_error = observer.write_error or exc
    if writer.error is not None and observer.write_error is None:
        observer.write_error = writer.error     # met by the flush thread after the last row
    writer.close()


def _abandon(prepared: PreparedRun, summary: RunSummary, grace: float) -> None:
    """An FMU call did not return: say so, and give the instances up (the loop thread stays in the
    FMU, which is never called again)."""
    summary.message += (f"; an FMU call did not return within {grace:g} s: ended without terminating "
                        f"the instances")
    for inst in list(prepared.sim.instances.values()):
        inst.abandon()


def _figures(summary: RunSummary, outcome: RunOutcome, writer, scenario, out_dir, drawer, token) -> RunOutcome:
    """The figures after the run; a Ctrl-C here ends the run as interrupted, a drawing error is recorded."""
    try:
        columns = analysis_columns(writer, scenario, summary.rows)
        written = _draw(out_dir, columns, scenario, summary.as_dict()["violation_time"], drawer)
        summary.figures = [p.name for p in written]
    except KeyboardInterrupt as exc:
        summary.status = "interrupted"
        summary.message = (f"{token.reason or str(exc) or 'SIGINT'} while the figures were drawn (the run itself "
                           f"ended {outcome.status} at t = {summary.t_end} s)")
        return write_summary(summary, out_dir, exc)
    except Exception as exc:  # noqa: BLE001 - figures are a by-product; the results stand
        summary.extra["figures_error"] = f"{type(exc).__name__}: {exc}"
    return write_summary(summary, out_dir, outcome.interrupted)


def run_scenario(scenario: Scenario, out_dir: Path, quiet: bool = False, progress: bool | None = None,
                 figures: bool = True, echo=print, prepared: PreparedRun | None = None,
                 time_limit: float | None = None, grace: float = GRACE_S, command=None, warn=None,
                 watch: bool = False) -> RunOutcome:
    """Co-simulate ``scenario`` into ``out_dir`` (see the module docstring).

    Parameters
    ----------
    scenario, out_dir : pptc.config.Scenario, Path
        The scenario and its run folder (:func:`pptc.runner.choose_out_dir`).
    quiet, progress, figures : bool, optional
        No build messages; a progress bar (default: on a terminal, not ``quiet``); the figures.
    prepared : PreparedRun, optional
        :func:`prepare_run` of ``scenario`` done already.
    time_limit, grace : float, optional
        Wall seconds after which the run stops (``timed_out``); seconds an FMU call may take after a
        stop request before the run ends without it.
    command, warn : optional
        What started the run (provenance.json; default ``sys.argv``); a callable for each warning line.
    watch : bool, optional
        Finish the run folder from a watcher process if this process dies during the run
        (:mod:`pptc.runner.deathwatch`; ``pptc run`` sets it).

    Returns
    -------
    RunOutcome
        ``interrupted``: the Ctrl-C that ended the run, if one did (rows and summary written first).
    """
    if prepared is None:
        prepared = prepare_run(scenario, (lambda *_: None) if quiet else echo)
    summary = _new_summary(scenario, prepared, time_limit)
    watches: list = []                  # the DeathWatch, once made (inside _run: a Ctrl-C there is handled)
    try:
        return _run(scenario, out_dir, prepared, summary, watches if watch else None, quiet, progress, figures,
                    time_limit, grace, command, warn)
    finally:
        for guard in watches:
            guard.close(abandoned=any(inst.fatal for inst in prepared.sim.instances.values()))


def _watch(prepared: PreparedRun, out_dir: Path, summary: RunSummary):
    """The run's :class:`DeathWatch`, or None where shared memory cannot be had (no ``memfd_create``
    outside Linux, no file descriptor left): the run goes on unwatched."""
    try:
        return DeathWatch(prepared, out_dir, summary)
    except (OSError, AttributeError):
        return None


def _run(scenario, out_dir, prepared, summary, watches, quiet, progress, figures, time_limit, grace, command,
         warn) -> RunOutcome:
    """:func:`run_scenario` once its summary exists; the DeathWatch, if ``watches`` is a list, goes there."""
    scenario = prepared.scenario        # with each loop's actuator (pptc.runner.prepare.with_actuator)
    experiment = Experiment(scenario.start, scenario.stop, scenario.step)
    numeric = all(prepared.sim.variable_type(r) != "String" for r in prepared.record)
    writer = drawer = guard = None
    try:
        guard = _watch(prepared, out_dir, summary) if watches is not None else None
        if guard is not None:
            watches.append(guard)
        writer = ResultsWriter(out_dir, prepared.record, numeric=numeric, keep=analysis_names(scenario),
                               ring=guard.ring if guard is not None else None)
        drawer = _start_drawing() if figures else None
        if guard is not None:
            guard.start()               # after the drawing child, which must not hold its pipe
        token, state = StopToken(), {"failure": None}
        observer = Observer(prepared, writer, token, experiment.steps, _progress_bar(scenario, experiment.steps,
                                                                                    quiet, progress))
        loop = LoopThread(_cosimulation(prepared, experiment, observer, out_dir, command, state, warn), token)
    except ResultsWriteError as exc:
        summary.status, summary.message = "write_failed", str(exc)
        return write_summary(summary, out_dir)
    except KeyboardInterrupt as exc:        # before the loop: the run folder still gets its summary
        return _interrupted_before_start(summary, writer, drawer, out_dir, exc)
    try:
        wall = _step_all(loop, writer, observer, time_limit, grace)
        loop.result()                   # what went wrong that is not an FMU's failure (an archive refused ...)
        finish_summary(summary, observer, prepared, token, time_limit, wall, state["failure"],
                       spectrum=not loop.abandoned)
        if loop.abandoned:
            _abandon(prepared, summary, grace)
        outcome = write_summary(summary, out_dir, loop.interrupted)
        if guard is not None:
            guard.summary_written()
        if figures and summary.rows > 1 and summary.status not in NO_FIGURES and outcome.exit_code != 5:
            outcome = _figures(summary, outcome, writer, scenario, out_dir, drawer, token)
        return outcome
    except KeyboardInterrupt as exc:    # before the loop's own handling began (results.csv starting to flush)
        if loop.started:
            raise
        return _interrupted_before_start(summary, writer, None, out_dir, exc)
    finally:
        if drawer is not None:
            drawer.close()


def _interrupted_before_start(summary: RunSummary, writer, drawer, out_dir: Path, exc: KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) after the run folder was taken and before the loop started: results.csv
    closed with its header, summary.json with status ``interrupted``."""
    if drawer is not None:
        drawer.close()
    if writer is not None:
        writer.close()
    summary.status = "interrupted"
    summary.message = f"{str(exc) or 'SIGINT'} before the first communication point"
    return write_summary(summary, out_dir, exc)


def _new_summary(scenario: Scenario, prepared: PreparedRun, time_limit) -> RunSummary:
    summary = RunSummary(scenario.name, str(scenario.source),
                         {"start": scenario.start, "stop": scenario.stop, "step": scenario.step,
                          "order": scenario.order, "decimation": scenario.decimation},
                         fmus={name: str(p) for name, p in prepared.paths.items()},
                         warnings=list(prepared.warnings))
    if time_limit is not None:
        summary.extra["time_limit_s"] = time_limit
    return summary


def _step_all(loop: LoopThread, writer: ResultsWriter, observer: Observer, time_limit, grace) -> float:
    """Start the loop, wait for it (:meth:`LoopThread.wait`), close results.csv; the wall time."""
    wall0 = time.perf_counter()
    writer.start_flushing()             # rows before a hung FMU call reach the file
    try:
        loop.wait(time_limit, grace)
    finally:
        wall = time.perf_counter() - wall0
        _close_writer(writer, observer)
        if observer.bar is not None:
            observer.bar.close()
    return wall


def _check_working_folder() -> None:
    """fmpy loads an FMU's library from its folder and changes back to the working folder: one that
    was deleted (a shell left in it) fails every instantiation; refused before anything is made."""
    try:
        os.getcwd()
    except OSError as exc:
        raise InputError(f"the working folder cannot be used ({exc.strerror or exc}; deleted?): fmpy needs it to "
                         f"load an FMU; change to a folder that exists") from None


def _check_recordable(scenario: Scenario) -> None:
    """The run's ``scenario.toml`` can name the scenario's files: a path that is not UTF-8 text (a
    byte the file system allows, which TOML cannot hold) is refused before any folder is made."""
    try:
        scenario_toml(scenario).encode("utf-8")
    except UnicodeEncodeError as exc:
        line = exc.object[:exc.start].rpartition("\n")[2] + exc.object[exc.start:].partition("\n")[0]
        shown = line.encode("utf-8", "backslashreplace").decode("utf-8")
        raise InputError(f"a path that is not UTF-8 text cannot be recorded in the run's scenario.toml "
                         f"({shown}); rename the file") from None


def run_in_folder(scenario: Scenario, out=None, force: bool = False, log=None, **options) -> RunOutcome:
    """Prepare ``scenario`` (nothing is made before it checks), take its run folder
    (:func:`~pptc.runner.outdir.choose_out_dir`: ``out``, or a new ``runs/<name>``) and run it
    there (:func:`run_scenario` with ``options``); what ``pptc run``, :func:`pptc.run` and a study
    point do.

    Raises
    ------
    pptc.errors.InputError
        The scenario against its FMUs, or the folder.
    """
    _check_working_folder()
    prepared = prepare_run(scenario, log or (lambda *_: None))
    _check_recordable(scenario)
    out_dir = choose_out_dir(scenario, None if out is None else str(out), force)
    try:
        return run_scenario(scenario, out_dir, prepared=prepared, **options)
    finally:
        release(out_dir)        # the folder's lock: the next run may take it
