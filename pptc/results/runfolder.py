"""A run folder as Python objects: :class:`RunResult` and :func:`load_run`.

What ``pptc run`` writes (``results.csv``, ``summary.json``, ``provenance.json``) read back
exactly: floats are written with the shortest representation that reads back to the same double.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from ..errors import EXIT_CODES, EXIT_USAGE, InputError, RunFolderError

__all__ = ["RunResult", "load_run", "read_results"]


class RunResult:
    """The outcome of one run.

    Attributes
    ----------
    status : str
        ``ok``, ``terminated``, ``bound_violated``, ``error``, ``write_failed``, ``timed_out`` or ``interrupted``.
    exit_code : int
        What ``pptc run`` would exit with (:data:`pptc.errors.EXIT_CODES`).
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
            from ..names import hint

            raise KeyError(f"{name!r}: not recorded{hint(name, self.names)}") from None

    def __contains__(self, name) -> bool:
        return name == "time" or name in self.variables

    def to_dataframe(self):
        """A pandas DataFrame indexed by time, one column per recorded variable (needs pandas).

        Negative zeros become 0 (``x + 0.0``, equal to ``x`` and exact for every other value):
        pandas prints -0.0 as ``-0.000000``, which v is at t = 0 (the arrays of :attr:`variables`
        keep the sign, as results.csv does)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("to_dataframe() needs pandas: pip install pandas") from None
        columns = {k: v + 0.0 if v.dtype.kind == "f" else v for k, v in self.variables.items()}
        return pd.DataFrame(columns, index=pd.Index(self.time + 0.0, name="time"))

    def __repr__(self) -> str:
        s = self.summary
        ratio = s.get("max_bound_ratio")
        return (f"<RunResult {s.get('scenario')}: {self.status}, t_end = {s.get('t_end')}, "
                f"{len(self.time)} rows x {len(self.variables)} variables, max |e1|/edge = "
                f"{'-' if ratio is None else format(ratio, '.4g')}"
                f"{'' if self.out_dir is None else f', in {self.out_dir}'}>")


def read_results(path) -> dict:
    """``results.csv`` as ``{column: numpy array}`` (floats exactly as written; str for String columns).

    Raises
    ------
    ValueError
        An empty file, or a row whose number of cells is not the header's (naming the row).
    """
    with open(path, encoding="utf-8-sig", newline="") as f:      # a BOM (a spreadsheet's save) is dropped
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError("is empty (no header row)")
    header, body = rows[0], rows[1:]
    for i, row in enumerate(body, start=2):
        if len(row) != len(header):
            raise ValueError(f"line {i} has {len(row)} cells, the header {len(header)} (a truncated or edited file)")
    columns = {}
    for j, name in enumerate(header):
        cells = [r[j] for r in body]
        try:
            columns[name] = np.array([float(c) for c in cells], dtype=float)
        except ValueError:
            columns[name] = np.array(cells, dtype=str)
    return columns


def load_run(run_dir) -> RunResult:
    """A run folder written before (by ``pptc run`` or :func:`pptc.run`) as a :class:`RunResult`.

    Raises
    ------
    pptc.errors.RunFolderError
        Not a run folder, or one whose files cannot be read (one line naming the file).
    pptc.errors.InputError
        ``run_dir`` is not a path.
    """
    try:
        run_dir = Path(run_dir)
    except TypeError:
        run_dir = None
    if run_dir is None or "\0" in str(run_dir):
        raise InputError("must be a path (a str or os.PathLike without NUL bytes)", key="run_dir")
    if not (run_dir / "results.csv").is_file() or not (run_dir / "summary.json").is_file():
        raise RunFolderError("not a run folder (no results.csv and summary.json)", run_dir)
    summary = _read_json(run_dir / "summary.json")
    prov_file = run_dir / "provenance.json"
    provenance = _read_json(prov_file) if prov_file.is_file() else {}
    try:
        columns = read_results(run_dir / "results.csv")
    except (OSError, ValueError, csv.Error) as exc:
        raise RunFolderError(f"cannot read the results: {getattr(exc, 'strerror', None) or exc}",
                             run_dir / "results.csv") from None
    if "time" not in columns:
        raise RunFolderError("has no time column", run_dir / "results.csv")
    _check_summary(summary, run_dir / "summary.json")
    code = EXIT_USAGE if summary.get("failed_at_initialization") else EXIT_CODES.get(summary.get("status", ""), 4)
    return RunResult(summary.get("status"), code, summary, provenance, columns, run_dir)


_SUMMARY_TYPES: dict[str, type | tuple[type, ...]] = {"status": str, "scenario": str, "source": str, "message": str, "t_end": (int, float),
                  "max_bound_ratio": (int, float), "violation_time": (int, float), "rows": int, "steps": int,
                  "failed_at_initialization": bool, "loops": dict, "warnings": list}
"""What each summary.json key read back must be (or null) for :class:`RunResult` and the figures."""


def _check_summary(summary: dict, path: Path) -> None:
    for key, kind in _SUMMARY_TYPES.items():
        value = summary.get(key)
        if value is not None and (not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)
                                                                  and key != "failed_at_initialization")):
            raise RunFolderError(f"{key} is {type(value).__name__} {str(value)[:40]!r}, not what pptc writes", path,
                                 key)


def _read_json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as exc:
        problem = "nested too deeply" if isinstance(exc, RecursionError) else getattr(exc, "strerror", None) or exc
        raise RunFolderError(f"cannot read: {problem}", path) from None
    if not isinstance(data, dict):
        raise RunFolderError("is not a JSON object", path)
    return data
