"""The results of a run, a study and a tune as Python objects that show themselves in Jupyter.

- :class:`RunResult` - :class:`pptc.results.RunResult` with ``_repr_html_``;
- :class:`StudyResult` - a study folder's table (``points.csv``) as numpy arrays, its scan;
- :class:`TuneResult` - a tune folder's ``tune.json`` and ``designs.csv`` (arrays).

Each has ``to_pandas()`` (needs pandas) and reads only the files its folder has.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..errors import RunFolderError
from ..results import runfolder
from .notebook import card, figure_html, line_png
from .run_report import status_sentence
from .study_report import study_sentence, varied_columns
from .tables import read_table
from .tune_report import tune_sentence

__all__ = ["RunResult", "StudyResult", "TuneResult", "load_study", "load_tune", "columns_of"]


def columns_of(header: list[str], rows: list[dict]) -> dict:
    """A table's columns as numpy arrays: float where every cell is a number or empty (NaN), bool
    where every cell is a bool, else str."""
    out = {}
    for k in header:
        cells = [r.get(k) for r in rows]
        present = [c for c in cells if c is not None]
        if present and all(isinstance(c, bool) for c in present) and len(present) == len(cells):
            out[k] = np.array(cells, dtype=bool)
        elif all(isinstance(c, float) for c in present):
            out[k] = np.array([math.nan if c is None else c for c in cells], dtype=float)
        else:
            out[k] = np.array(["" if c is None else str(c) for c in cells], dtype=str)
    return out


def _pandas(columns: dict, what: str):
    try:
        import pandas as pd
    except ImportError:
        raise ImportError(f"{what}.to_pandas() needs pandas: pip install pandas") from None
    return pd.DataFrame(columns)


class RunResult(runfolder.RunResult):
    """:class:`pptc.results.RunResult`, shown in Jupyter as its status, metrics and e1 in its funnel.

    ``report_problem``: why report.html could not be written (None: written, or not asked for)."""

    report_problem: str | None = None

    @classmethod
    def of(cls, result: runfolder.RunResult) -> "RunResult":
        """The same result (the same arrays) as this class."""
        new = cls(result.status, result.exit_code, result.summary, result.provenance,
                  {"time": result.time, **result.variables}, result.out_dir)
        return new

    def _main_plot(self) -> str:
        from .run_report import loops_of

        loops = loops_of(self.out_dir, self) if self.out_dir is not None else \
            [(str(a.get("label")), dict(a.get("signals") or {})) for a in self.provenance.get("analysis") or []]
        sig = loops[0][1] if loops else {}
        names = [sig.get(k) for k in ("e1", "band_upper", "band_lower")]
        series = {label: self.variables[n] for label, n in zip(("e1", "band upper", "band lower"), names)
                  if n in self.variables and self.variables[n].dtype.kind == "f"}
        if not series:
            first = next(n for n, v in self.variables.items() if v.dtype.kind == "f")
            series = {first: self.variables[first]}
        return line_png(self.time, series, "time (s)", "e1" if "e1" in series else "", "e1 in its funnel"
                        if "e1" in series else next(iter(series)))

    def _repr_html_(self) -> str:
        s = self.summary
        kind, sentence = status_sentence(s)
        metrics = [(k, s.get(k)) for k in ("max_bound_ratio", "rms_e1_last_10s", "max_abs_v", "t_end")]
        plot = figure_html(self._main_plot) if len(self.time) >= 2 else ""
        return card(f"Run {s.get('scenario')}: {self.status}", sentence, kind, metrics, plot, self.out_dir)


class StudyResult:
    """A study's points: ``columns`` (``{column: numpy array}``, points.csv's), ``rows`` (dicts).

    Attributes
    ----------
    name : str
    out_dir : pathlib.Path or None
        The study folder (None: it went to a temporary folder).
    engine : str
        ``fmu`` or ``batch``.
    scan : dict or None
        ``max_step.json`` of a ``find_max_step`` scan (``safe_step`` ...).
    notes : list of str
        What the engine said (a study the batch engine cannot run, on the FMU engine).
    report_problem : str or None
        Why report.html could not be written (None: written, or not asked for).
    """

    report_problem: str | None = None

    def __init__(self, name: str, header: list[str], rows: list[dict], out_dir, engine: str, scan=None,
                 notes=()) -> None:
        self.name, self.header, self.rows, self.out_dir = name, header, rows, out_dir
        self.engine, self.scan, self.notes = engine, scan, list(notes)
        self.columns = columns_of(header, rows)

    def __getitem__(self, column: str) -> np.ndarray:
        try:
            return self.columns[column]
        except KeyError:
            from ..names import hint

            raise KeyError(f"{column!r}: no such column{hint(column, self.header)}") from None

    def __len__(self) -> int:
        return len(self.rows)

    @property
    def held(self) -> int:
        """Points whose funnel held."""
        return sum(1 for r in self.rows if r.get("funnel_held") is True)

    def to_pandas(self):
        """points.csv as a pandas DataFrame (needs pandas)."""
        return _pandas(self.columns, "StudyResult")

    def __repr__(self) -> str:
        return (f"<StudyResult {self.name}: {len(self.rows)} points ({self.engine} engine), funnel held in "
                f"{self.held}{'' if self.out_dir is None else f', in {self.out_dir}'}>")

    def _main_plot(self) -> str:
        if self.scan is not None:
            steps, ratio = self["step"], self["max_bound_ratio"]
            order = np.argsort(steps)
            return line_png(steps[order], {"max |e1|/edge": ratio[order]}, "step (s)", "max |e1|/edge",
                            "the steps tried", log_x=True, log_y=True, points=True)
        column = next(k for k in varied_columns(self.header) if self.columns[k].dtype.kind == "f")
        return line_png(self[column], {"max |e1|/edge": self["max_bound_ratio"]}, column, "max |e1|/edge",
                        "the points", points=True)

    def _repr_html_(self) -> str:
        kind, sentence = study_sentence(self.rows, self.engine)
        if self.scan is not None:
            safe = self.scan.get("safe_step")
            sentence = f"{'No safe step' if safe is None else f'Safe step {safe:g} s'}. {sentence}"
        ratio = self.columns.get("max_bound_ratio")
        worst = float(np.nanmax(ratio)) if ratio is not None and np.isfinite(ratio).any() else None
        plot = figure_html(self._main_plot) if self.rows else ""
        return card(f"Study {self.name}", sentence, kind, [("points", len(self.rows)), ("funnel held", self.held),
                                                          ("worst max |e1|/edge", worst)], plot, self.out_dir)


class TuneResult:
    """A tune's outcome: ``summary`` (tune.json), ``designs`` (designs.csv as numpy arrays).

    Attributes
    ----------
    best : dict
        ``{parameter: value}`` of the best design; ``objective``, ``holds`` its value.
    exit_code : int
        What ``pptc tune`` exits with (0: the tuned design holds through the FMUs).
    report_problem : str or None
        Why report.html could not be written (None: written, or not asked for).
    """

    report_problem: str | None = None

    def __init__(self, summary: dict, header: list[str], rows: list[dict], out_dir, exit_code: int) -> None:
        self.summary, self.out_dir, self.exit_code = summary, out_dir, exit_code
        self.designs = columns_of(header, rows)
        best = summary.get("best") or {}
        self.name = Path(str(summary.get("tune") or "tune")).stem if out_dir is None else Path(out_dir).name
        self.best, self.objective, self.holds = dict(best.get("values") or {}), best.get("objective"), best.get("holds")

    def to_pandas(self):
        """designs.csv as a pandas DataFrame (needs pandas)."""
        return _pandas(self.designs, "TuneResult")

    def __repr__(self) -> str:
        values = ", ".join(f"{k} = {v:.4g}" for k, v in self.best.items())
        return f"<TuneResult {self.name}: best {values}, objective {self.objective:.4g}, holds {self.holds}>"

    def _main_plot(self) -> str:
        objective = self.designs["objective"]
        so_far = np.fmin.accumulate(objective)
        index = np.arange(1, len(objective) + 1)
        return line_png(index, {"design": objective, "best so far": so_far}, "design", "objective", "convergence",
                        log_y=bool(np.all(objective[np.isfinite(objective)] > 0)), points=("design",))

    def _repr_html_(self) -> str:
        kind, sentence = tune_sentence(self.summary)
        base = self.summary.get("baseline") or {}
        metrics = [(f"best {k}", v) for k, v in self.best.items()] + [
            ("objective (best)", self.objective), ("objective (base scenario)", base.get("objective"))]
        plot = figure_html(self._main_plot) if "objective" in self.designs and len(self.designs["objective"]) else ""
        return card(f"Tune {self.name}", sentence, kind, metrics, plot, self.out_dir)


def load_study(folder, engine: str | None = None, notes=()) -> StudyResult:
    """A study folder (``points.csv``, ``max_step.json``) as a :class:`StudyResult`."""
    folder = Path(folder)
    if not (folder / "points.csv").is_file():
        raise RunFolderError("not a study folder (no points.csv)", folder)
    header, rows = read_table(folder / "points.csv")
    scan = None
    if (folder / "max_step.json").is_file():
        try:
            scan = json.loads((folder / "max_step.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raise RunFolderError("cannot read", folder / "max_step.json") from None
    if engine is None:
        engine = "fmu" if (folder / "points").is_dir() else "batch"
    return StudyResult(folder.name, header, rows, folder, engine, scan, notes)


def load_tune(folder, exit_code: int | None = None) -> TuneResult:
    """A tune folder (``tune.json``, ``designs.csv``) as a :class:`TuneResult`."""
    folder = Path(folder)
    try:
        summary = json.loads((folder / "tune.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise RunFolderError("not a tune folder (no readable tune.json)", folder) from None
    header, rows = read_table(folder / "designs.csv") if (folder / "designs.csv").is_file() else ([], [])
    if exit_code is None:
        best, check = summary.get("best") or {}, summary.get("check")
        exit_code = 3 if not best.get("holds") else 0 if not check or check.get("held") == check.get("draws") else \
            4 if check.get("failed") else 3
    return TuneResult(summary, header, rows, folder, exit_code)
