"""``report.html``: one self-contained page per run, study and tune folder, to open in a browser.

- :func:`write_report` - the report of a folder (its kind found from its files), written into it;
- :func:`report_kind` - ``"run"``, ``"study"`` or ``"tune"``;
- :mod:`pptc.report.run_report`, :mod:`pptc.report.study_report`, :mod:`pptc.report.tune_report` -
  what each holds (docs/reports.md); :mod:`pptc.report.page` - the page and its inlined scripts;
- :mod:`pptc.report.notebook` - the HTML a result shows in Jupyter (``_repr_html_``).

A report reads only the files the folder has, so it can be written for a folder from before
reports existed (``pptc report FOLDER``). Plots are Bokeh's, with BokehJS inlined: the page makes
no request to any server.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import RunFolderError
from ..results.files import write_file

__all__ = ["write_report", "try_write_report", "report_kind", "REPORT_NAME"]

REPORT_NAME = "report.html"


def report_kind(folder) -> str:
    """What a folder holds: ``run`` (summary.json), ``tune`` (tune.json) or ``study`` (points.csv,
    max_step.json).

    Raises
    ------
    pptc.errors.RunFolderError
        None of these (one line naming the folder).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise RunFolderError("is not a folder", folder)
    if (folder / "tune.json").is_file():
        return "tune"
    if (folder / "summary.json").is_file():
        return "run"
    if (folder / "points.csv").is_file() or (folder / "max_step.json").is_file():
        return "study"
    raise RunFolderError("not a run, study or tune folder (no summary.json, points.csv or tune.json)", folder)


def write_report(folder) -> Path:
    """Write ``report.html`` into a run, study or tune folder; returns its path.

    A tune folder's checks (``check/``, ``fresh/``) get their own reports, linked from the tune's.

    Raises
    ------
    pptc.errors.RunFolderError
        Not such a folder, or one whose files cannot be read.
    OSError
        The report cannot be written.
    """
    folder = Path(folder)
    kind = report_kind(folder)
    if kind == "run":
        from .run_report import run_page

        page = run_page(folder)
    elif kind == "study":
        from .study_report import study_page

        _point_reports(folder)
        page = study_page(folder)
    else:
        from .tune_report import tune_page

        written = [sub for sub in ("check", "fresh") if _sub_report(folder / sub)]
        page = tune_page(folder, written)
    return write_file(folder / REPORT_NAME, page.render())


POINT_REPORTS = 25
"""A study whose points kept their results.csv (``run.keep_results``) gets a report per point, linked
from its row, when it has at most this many such points (each report holds BokehJS: 1.3 MB)."""


def _point_reports(folder: Path) -> None:
    """The reports of a study's points that kept their rows (none past :data:`POINT_REPORTS`); a point
    whose report cannot be written is linked to its folder instead."""
    points = folder / "points"
    kept = sorted(p for p in points.iterdir() if (p / "results.csv").is_file()) if points.is_dir() else []
    if len(kept) > POINT_REPORTS:
        return
    for point in kept:
        report = point / REPORT_NAME
        if not report.is_file() or report.stat().st_mtime_ns < (point / "results.csv").stat().st_mtime_ns:
            try_write_report(point)


def _sub_report(folder: Path) -> bool:
    """A tune's check folder reported on its own; False when it is not a study folder."""
    try:
        if report_kind(folder) != "study":
            return False
        write_report(folder)
    except RunFolderError:
        return False
    return True


def try_write_report(folder) -> tuple[Path | None, str | None]:
    """:func:`write_report`, never raising: ``(path, None)``, or ``(None, problem)`` in one line.

    For the commands and the API, whose own result stands whether or not its report is written."""
    from ..errors import PptcError

    try:
        return write_report(folder), None
    except PptcError as exc:
        return None, " ".join(str(exc).split())
    except OSError as exc:
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        return None, f"{where}{exc.strerror or exc}"
    except Exception as exc:        # a report is an extra: a bug in it must not cost the results
        return None, f"{type(exc).__name__}: {' '.join(str(exc).split())}"
