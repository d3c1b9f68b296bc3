"""A study point: its typed description, running it as ``pptc run`` would, and its table row.

A point runs into a work folder of its own, renamed to ``points/<id>`` when it is complete, so
that two runs of one point (a scheduler may start a task twice) never mix their files: the first
complete one is kept. An interrupted point is run again next time; a point whose
``points/<id>/summary.json`` exists otherwise is not.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import uuid
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..config.criteria import unmet_criteria
from ..results.files import write_file
from ..results.rowformat import format_rows
from ..results.summary import sweep_values

__all__ = ["PointSpec", "point_spec", "point_specs", "iter_point_specs", "LazySpecs", "run_point_here", "run_point",
           "finished", "read_summary", "clean_stale", "table_row", "table_text", "KILL_MARGIN_S", "REUSE_AFTER", "RUN_AGAIN"]

KILL_MARGIN_S = 30.0
"""Seconds beyond a point's time limit before its process is killed (its own limit ends it first)."""

REUSE_AFTER = (0, 3)
"""Exit codes after which a worker process runs the next point (ok, bound violated): after any
other (an FMU error, a refused point, an interruption) its interpreter is not trusted with another."""


@dataclass(frozen=True)
class PointSpec:
    """Everything a worker needs to run one point (plain data: JSON and pickle travel)."""

    id: str
    block: str
    coordinates: dict
    parameters: dict
    step: float
    stop: float
    order: str
    decimation: int
    keep_results: bool
    scenario: str
    out_dir: str
    time_limit: float | None = None
    extra: dict = field(default_factory=dict)
    run_parameters: dict = field(default_factory=dict)  # the study's [run.parameters], under the point's own
    criteria: dict = field(default_factory=dict)        # the study's [criteria], judged on the point's summary

    def to_json(self) -> str:
        return json.dumps(asdict(self))


def point_spec(study, point, out_dir: Path) -> PointSpec:
    """The :class:`PointSpec` of ``point`` of ``study`` in the study folder ``out_dir``."""
    return point_specs(study, [point], out_dir)[0]


def point_specs(study, points, out_dir: Path) -> list[PointSpec]:
    """The :class:`PointSpec` of each of ``points`` of ``study`` in the study folder ``out_dir``: the
    points' own dicts and one copy of the study's ``[run.parameters]`` and ``[criteria]`` for all of
    them (nothing changes a spec's dicts; fewer objects for the garbage collector to walk)."""
    return list(iter_point_specs(study, points, out_dir))


def iter_point_specs(study, points, out_dir: Path):
    """:func:`point_specs` one at a time, as ``points`` (any iterable) gives them."""
    folder, scenario = os.path.join(out_dir, "points"), str(study.scenario_path)
    run_parameters, criteria = dict(study.parameters), dict(study.criteria)
    for point in points:
        yield PointSpec(point.id, point.block, point.coordinates, point.parameters, point.step, study.stop,
                        study.order, study.decimation, study.keep_results, scenario, os.path.join(folder, point.id),
                        study.time_limit, run_parameters=run_parameters, criteria=criteria)


class LazySpecs(Sequence):
    """A study's :class:`PointSpec` list, each made when it is first asked for (by index, slice or
    iteration), so that a batch study's first chunks run while its later points are drawn
    (:func:`pptc.studies.batch_run.batch_rows`); ``count``: how many ``specs`` (an iterator) gives."""

    def __init__(self, count: int, specs) -> None:
        self._count, self._specs = count, iter(specs)
        self._made: list = []

    def __len__(self) -> int:
        return self._count

    def _upto(self, n: int) -> None:
        made = self._made
        while len(made) < n:
            made.append(next(self._specs))          # a study gives as many points as it counts

    def __getitem__(self, index):
        if isinstance(index, slice):
            self._upto(index.indices(self._count)[1])
            return self._made[index]
        position = index + self._count if index < 0 else index
        if not 0 <= position < self._count:
            raise IndexError(index)
        self._upto(position + 1)
        return self._made[position]

    def __iter__(self):
        for position in range(self._count):
            self._upto(position + 1)
            yield self._made[position]


def run_point_here(spec: PointSpec, work: Path) -> tuple[int, str]:
    """Run ``spec`` into the folder ``work`` in this process, as ``pptc run --quiet --no-figures``
    would; returns (exit code, the one line ``pptc run`` would print on stderr, or "")."""
    from ..fmubuild import BUILTIN_NAMES
    from ..config.scenario import load_scenario
    from ..errors import PptcError
    from ..runner import run_in_folder

    try:
        scenario = load_scenario(spec.scenario, BUILTIN_NAMES).with_overrides(
            step=spec.step, stop=spec.stop, order=spec.order, decimation=spec.decimation)
        scenario = scenario.with_parameters({**spec.run_parameters, **spec.parameters})
        outcome = run_in_folder(scenario, work, quiet=True, figures=False, time_limit=spec.time_limit,
                                command=f"pptc sweep point {spec.id}")
    except PptcError as exc:
        return exc.exit_code, f"pptc run: error: {exc}"
    if outcome.status == "ok":
        return outcome.exit_code, ""
    return outcome.exit_code, f"pptc run {scenario.name}: {outcome.status}: {outcome.summary.get('message', '')}"


def read_summary(folder: Path):
    """A point's summary.json, or None when it is missing, truncated, nested too deeply or not a
    summary, or when the point's folder is a symbolic link (another study's point, perhaps: never
    taken as this one's)."""
    if Path(folder).is_symlink():
        return None
    try:
        data = json.loads((Path(folder) / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("status"), str) else None


RUN_AGAIN = ("interrupted", "write_failed")
"""Statuses of a point that is run again: stopped before its end, or its results not written (a
full disk: once there is space the point gives its result)."""


def finished(folder: Path) -> bool:
    """Done, and not to be run again: a readable summary of a run that neither was interrupted nor
    failed to write its results (a truncated or unreadable one, left by a process that died, means:
    run it again)."""
    summary = read_summary(folder)
    return summary is not None and summary.get("status") not in RUN_AGAIN


def clean_stale(points_dir: Path) -> int:
    """Remove the work folders (``.<id>.<pid>.<tag>``) of processes no longer alive."""
    removed = 0
    try:
        entries = list(Path(points_dir).iterdir())
    except OSError:
        return 0
    for entry in entries:
        parts = entry.name.split(".")
        if len(parts) == 4 and parts[0] == "" and parts[2].isdigit() and entry.is_dir():
            try:
                os.kill(int(parts[2]), 0)
                continue                    # alive (or not ours to ask)
            except ProcessLookupError:
                pass
            except OSError:
                continue
            shutil.rmtree(entry, ignore_errors=True)
            removed += 1
    return removed


def table_row(spec: PointSpec, summary: dict) -> dict:
    """The table row of a point: its varied values and the summary's metrics, whether the funnel
    held and, for a study with ``[criteria]``, whether they held and which did not
    (:func:`pptc.config.criteria.unmet_criteria`, joined with ``"; "``)."""
    row = {"point": spec.id, "block": spec.block, **spec.coordinates,
           **{f"set {k}": v for k, v in spec.parameters.items()}, "step": spec.step}
    row.update(sweep_values(summary))
    ratio = row.get("max_bound_ratio")
    row["funnel_held"] = row["status"] == "ok" and ratio is not None and ratio < 1.0
    if spec.criteria:
        unmet = unmet_criteria(spec.criteria, summary)
        row["criteria_held"] = not unmet
        row["criteria_failed"] = "; ".join(unmet)
    return row


_QUOTE = re.compile('[,"\r\n]')


def _quoted(text: str) -> str:
    """A csv field as :class:`csv.writer` (``QUOTE_MINIMAL``) writes it."""
    return '"' + text.replace('"', '""') + '"' if _QUOTE.search(text) else text


def _column_text(values: list) -> list[str]:
    """The csv fields of one column, as :class:`csv.writer` writes its values (``str``; None: empty):
    a column of plain floats and ints through :func:`pptc.results.rowformat.format_rows` (the same
    digits, in compiled code)."""
    present = [v for v in values if v is not None]
    if len(present) >= 2 and set(map(type, present)) <= {float, int}:
        text = format_rows([tuple(present)])         # the column as one row (of two or more values)
        fields = iter(text[:-1].decode("ascii").split(","))
        return ["" if v is None else next(fields) for v in values]
    return ["" if v is None else _quoted(v if type(v) is str else str(v)) for v in values]


def table_text(columns: list, rows: list[dict]) -> str:
    """points.csv's text: a header of ``columns`` and a line per row (its value of each column, empty
    where it has none), byte for byte what :class:`csv.writer` writes (``"\\r\\n"`` after each line),
    a column at a time (``tests/test_batch_points.py`` compares them)."""
    fields = [_column_text([row.get(c) for row in rows]) for c in columns]
    lines = [",".join(_quoted(str(c)) for c in columns)] + [",".join(line) for line in zip(*fields)]
    return "\r\n".join(lines) + "\r\n"


def _interrupted(code: int) -> bool:
    return code in (130, -signal.SIGINT, -signal.SIGTERM)


def _last_line(text: str) -> str:
    """The last line of what a point's process said (a traceback's is its exception), as one line."""
    lines = [line.strip() for line in (text or "").splitlines() if line.strip()]
    return lines[-1] if lines else ""


def _record(spec: PointSpec, work: Path, code: int, message: str, killed: bool) -> None:
    """Write the point's summary.json into ``work``: the run's own, with its exit code, or why it has none."""
    work.mkdir(parents=True, exist_ok=True)
    done = work / "summary.json"
    if done.is_file():
        summary = json.loads(done.read_text(encoding="utf-8"))
    else:                       # refused before running: record why, so that it is not run again
        summary = {"status": "error", "message": _last_line(message) or f"exit code {code}"}
    summary["exit_code"] = code
    summary["study_point"] = {"id": spec.id, "block": spec.block}      # whose folder it is (sweep.clean_failed)
    if code < 0:                # killed by a signal: keep what it said, for the record
        summary["stderr_tail"] = message[-2000:]
    if killed:
        summary.update(status="timed_out", message=f"killed: still running {KILL_MARGIN_S:g} s after its time "
                                                   f"limit of {spec.time_limit:g} s")
    write_file(done, json.dumps(summary, indent=2))
    if not spec.keep_results:
        (work / "results.csv").unlink(missing_ok=True)


def run_point(spec: PointSpec, execute) -> dict:
    """Run one point (unless done) with ``execute(spec, work) -> (exit code, message, killed)`` and
    return its table row (see the module docstring)."""
    out = Path(spec.out_dir)
    if not finished(out):
        work = out.with_name(f".{out.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}")
        try:
            code, message, killed = execute(spec, work)
            if _interrupted(code):      # record nothing: the point runs again next time
                return table_row(spec, {"status": "interrupted", "message": "interrupted", "exit_code": code})
            _record(spec, work, code, message, killed)
            if not finished(out):
                if out.is_symlink():
                    out.unlink()        # a link planted in its place: replaced, its target left alone
                elif out.exists():
                    shutil.rmtree(out)  # an interrupted earlier run
                try:
                    work.rename(out)
                except OSError:         # another run of this point finished first: keep that one
                    pass
        finally:
            shutil.rmtree(work, ignore_errors=True)
    summary = read_summary(out)
    if summary is None:
        summary = {"status": "error", "message": f"{out}/summary.json: unreadable"}
    return table_row(spec, summary)
