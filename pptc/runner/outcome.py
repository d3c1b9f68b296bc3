"""The end of a run: its status and message, the summary filled from the loop, summary.json written."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..errors import EXIT_WRITE_FAILED, FmuCallError
from ..results.summary import RunSummary
from ..results.writer import ResultsWriter, read_columns

__all__ = ["RunOutcome", "finish_summary", "write_summary", "analysis_names", "analysis_columns", "INIT_CALLS"]

INIT_CALLS = ("fmi2Instantiate", "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
              "fmi3InstantiateCoSimulation", "fmi3EnterInitializationMode", "fmi3ExitInitializationMode")


@dataclass
class RunOutcome:
    """What :func:`pptc.runner.run_scenario` returns: the status, the exit code ``pptc run`` gives,
    the run folder and summary.json as a dict; ``interrupted`` is the Ctrl-C that ended the run."""

    status: str
    exit_code: int
    out_dir: Path
    summary: dict = field(default_factory=dict)
    interrupted: KeyboardInterrupt | None = None


def _loop_violated(sim, spec) -> bool:
    """Does the loop's status output say 1 (bound violated), as read after a failed call when it
    was (:meth:`pptc.master.CoSimulation.run`: the same in both orders), else at the last point?"""
    name = spec.signals.get("status")
    values = sim.values_after_failure if sim.values_after_failure is not None else sim.values
    return name is not None and values[sim.slot(name)] == 1


def _status(observer, sim, scenario, token, time_limit, failure) -> tuple[str, str]:
    """(status, message) of the run, the first that applies: an FMU failed (a bound violation when a
    loop's status output says 1), a write failed, a connected value was not finite, an FMU asked to
    end the run, the run was stopped; else ok."""
    if failure is not None:
        return ("bound_violated" if any(_loop_violated(sim, spec) for spec in scenario.analysis) else "error",
                str(failure))
    if observer.write_error is not None:
        return "write_failed", str(observer.write_error)
    if observer.bad_connection is not None:
        name, value, t = observer.bad_connection
        return "error", f"{name} is {value} at t = {t:.9g} s: a connected variable must be finite"
    if sim.termination is not None:
        return "terminated", str(sim.termination)
    if token.status == "timed_out":
        return "timed_out", (f"the time limit of {time_limit:g} s was reached at t = "
                             f"{observer.t if observer.t is not None else scenario.start:.9g} s")
    if token.status is not None:
        return token.status, f"{token.reason} at t = {observer.t:.9g} s" if observer.t is not None else token.reason
    return "ok", ""


def _read_back(summary: RunSummary, writer: ResultsWriter, names):
    """Columns ``names`` of the run: kept by the writer, or read back from results.csv."""
    columns = writer.kept_columns(names)
    if columns is not None:
        return columns, 1
    columns, stride = read_columns(writer.path, names, writer.rows)
    if stride > 1:
        summary.extra["readback_stride"] = stride
    return columns, stride


def finish_summary(summary: RunSummary, observer, prepared, token, time_limit, wall: float,
                   failure: FmuCallError | None, spectrum: bool = True) -> None:
    """Fill the summary from the observer's state at the end of a run."""
    scenario, sim = prepared.scenario, prepared.sim
    status, message = _status(observer, sim, scenario, token, time_limit, failure)
    t_end = observer.t
    duration = (t_end - scenario.start) if t_end is not None else 0.0
    columns, stride = {}, 1
    v_names = [a.signals["v"] for a in scenario.analysis if a.signals.get("v")]
    if spectrum and observer.writer.rows and v_names:
        try:
            columns, stride = _read_back(summary, observer.writer, v_names)
        except OSError:
            columns, stride = {}, 1
    for metrics, spec in zip(observer.loops, scenario.analysis):
        if failure is not None and sim.values_after_failure is not None:
            metrics.include_failure_sample(sim.values_after_failure)
        v = columns.get(spec.signals.get("v"))
        s = metrics.summary(duration, v, scenario.step * scenario.decimation * stride, spec.min_frequency_hz)
        s["violation_time"] = t_end if status == "bound_violated" and _loop_violated(sim, spec) else None
        summary.set_loop(metrics.label, s)
    if status == "bound_violated" and prepared.hint:
        message = f"{message}; {prepared.hint}"
    summary.status, summary.message = status, message
    summary.t_end, summary.steps, summary.wall_s = t_end, sim.steps_done, wall
    summary.failed_instance = failure.instance if failure else (observer.bad_connection[0].partition(".")[0]
                                                                if observer.bad_connection else None)
    summary.failed_call = failure.function if failure else None
    summary.failed_at_initialization = failure is not None and (failure.function in INIT_CALLS or not sim.initialized)
    summary.fmu_messages = [str(r) for r in prepared.log.errors()]
    summary.rows = observer.writer.rows
    summary.non_finite = dict(observer.non_finite)


def write_summary(summary: RunSummary, out_dir: Path, interrupted=None) -> RunOutcome:
    """summary.json; if it cannot be written, the run's status becomes write_failed."""
    try:
        summary.write(out_dir)
    except OSError as exc:
        summary.extra["write_error"] = f"cannot write {out_dir}/summary.json: {exc.strerror or exc}"
        return RunOutcome("write_failed", EXIT_WRITE_FAILED, out_dir, summary.as_dict(), interrupted)
    return RunOutcome(summary.status, summary.exit_code, out_dir, summary.as_dict(), interrupted)


def analysis_names(scenario) -> list[str]:
    """The recorded variables the analysis loops name (what the figures and metrics read)."""
    names: list[str] = []
    for a in scenario.analysis:
        for value in a.signals.values():
            names += value if isinstance(value, list) else [value] if isinstance(value, str) else []
    return list(dict.fromkeys(names))


def analysis_columns(writer: ResultsWriter, scenario, rows: int) -> dict:
    """The analysis columns for the figures: kept by the writer, or read back from results.csv."""
    names = analysis_names(scenario)
    columns = writer.kept_columns(names)
    if columns is None:
        columns, _ = read_columns(writer.path, names, rows)
    return columns
