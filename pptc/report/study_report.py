"""The report of a study folder (``pptc sweep``): the table of points, the scan, the figures.

Read from the files the folder has: ``points.csv`` (the points, or the steps a scan tried),
``max_step.json`` (a ``--find-max-step`` scan), the PNG figures, and ``points/<id>/`` (a point's
run folder, linked from its row: the FMU engine; the batch engine writes none, so a point's row is
its record).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from .page import Page, esc, image, number, table
from .plots import scatter_plot
from .tables import numeric_column, read_table

__all__ = ["study_page", "study_sentence", "varied_columns", "FAILED"]

FAILED = ("error", "timed_out", "write_failed")
_SCAN_EFFORT = ("max_abs_v", "v_total_variation_per_s")
_TAIL = ("step", "status", "message", "exit_code")


def varied_columns(header: list[str]) -> list[str]:
    """The varied parameters' columns of points.csv (between ``block`` and the metrics)."""
    end = next((i for i, k in enumerate(header) if k in _TAIL or k == "phase"), len(header))
    return [k for k in header[2:end] if not k.startswith("set ")]


def study_sentence(rows: list[dict], engine: str) -> tuple[str, str]:
    """How the points ended, in one sentence, and its kind (``ok``, ``warn``, ``bad``)."""
    held = sum(1 for r in rows if r.get("funnel_held") is True)
    failed = sum(1 for r in rows if r.get("status") in FAILED)
    violated = len(rows) - held - failed
    crit = [r.get("criteria_held") for r in rows if r.get("criteria_held") is not None]
    criteria = f"; the criteria held in {sum(1 for c in crit if c is True)}" if crit else ""
    kind = "ok" if held == len(rows) and all(c is True for c in crit) else "bad" if held == 0 else "warn"
    return kind, (f"{len(rows)} points ({engine} engine): the funnel held in {held}, was violated in {violated}, "
                  f"{failed} failed{criteria}.")


def _engine(folder: Path, rows: list[dict]) -> str:
    points = folder / "points"
    return "fmu" if any((points / str(r.get("point"))).is_dir() for r in rows) else "batch"


def _point_cell(folder: Path, point, engine: str):
    pid = esc(point)
    run = folder / "points" / str(point)
    if engine == "fmu" and run.is_dir():
        target = f"points/{pid}/report.html" if (run / "report.html").is_file() else f"points/{pid}/"
        return (f'<a id="p-{pid}" href="{target}">{pid}</a>', str(point))
    return (f'<span id="p-{pid}">{pid}</span>', str(point))


def _points_table(folder: Path, header: list[str], rows: list[dict], engine: str) -> str:
    shown = [k for k in header if k not in ("message",)] + (["message"] if "message" in header else [])
    body = [[_point_cell(folder, r.get("point"), engine)] + [r.get(k) for k in shown[1:]] for r in rows]
    classes = ["held" if r.get("funnel_held") is True and r.get("criteria_held") is not False else "failed"
               for r in rows]
    note = ("Each point links to its report, where the study kept its rows (<code>run.keep_results</code>, at "
            "most 25 points), else to its run folder."
            if engine == "fmu" else "The batch engine writes no run folder per point: its row is its record "
                                    "(run it again on its own with <code>pptc run</code> and the row's values).")
    return f"<p class='muted'>{note}</p>" + table(shown, body, "points", classes)


def _scan(page: Page, folder: Path) -> None:
    try:
        scan = json.loads((folder / "max_step.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    tried = [e for e in scan.get("evaluations") or [] if isinstance(e, dict)]
    tried.sort(key=lambda e: e.get("step") or 0.0)
    safe, failing = scan.get("safe_step"), scan.get("smallest_failing_step")
    text = (f"<p>Safe step: <b>{esc(number(safe))} s</b>; smallest failing step: {esc(number(failing))} s"
            f"{' (' + esc(', '.join(scan.get('failed_at_smallest_failing_step') or [])) + ')' if failing else ''}; "
            f"{len(tried)} steps tried. {esc(scan.get('note') or '')}</p>")
    page.section("Max-step scan", text)
    if not tried:
        return
    steps = [float(e["step"]) for e in tried]
    labels = [f"{e.get('phase', '')} {e.get('status', '')}" for e in tried]
    ratio = [e.get("max_bound_ratio") if isinstance(e.get("max_bound_ratio"), float) else math.nan for e in tried]
    page.plot(scatter_plot("max |e1| / band edge against the step", steps, {"max |e1|/edge": ratio}, "step (s)",
                           "max |e1| / edge", x_log=True, names=labels, lines=True, y_log=True))
    effort = {k: [e.get(k) if isinstance(e.get(k), float) else math.nan for e in tried] for k in _SCAN_EFFORT}
    effort = {k: v for k, v in effort.items() if any(isinstance(x, float) and math.isfinite(x) for x in v)}
    if effort:
        page.plot(scatter_plot("Effort against the step", steps, effort, "step (s)", "effort", x_log=True,
                               names=labels, lines=True, y_log=True))


def _parameter_plots(page: Page, header: list[str], rows: list[dict]) -> None:
    names = [str(r.get("point")) for r in rows]
    ratio = numeric_column(rows, "max_bound_ratio")
    for column in varied_columns(header)[:4]:
        x = numeric_column(rows, column)
        if any(math.isfinite(v) for v in x):
            page.plot(scatter_plot(f"max |e1| / band edge against {column}", x, {"max |e1|/edge": ratio}, column,
                                   "max |e1| / edge", names=names))


def study_page(folder) -> Page:
    """The report of a study folder (``points.csv``; ``max_step.json`` for a scan)."""
    folder = Path(folder)
    header, rows = read_table(folder / "points.csv") if (folder / "points.csv").is_file() else ([], [])
    name = folder.name
    scan = (folder / "max_step.json").is_file()
    engine = _engine(folder, rows)
    page = Page(f"pptc sweep {name}")
    kind, sentence = study_sentence(rows, "fmu" if scan else engine)
    if scan:
        sentence = f"A scan of the communication step: {sentence}"
    page.add(f"<h1>Study {esc(name)}</h1><p class='muted'>{esc(folder)}</p>"
             f'<p class="status {kind}" id="status">{esc(sentence)}</p>')
    if scan:
        _scan(page, folder)
    elif rows:
        page.section("Points against the varied parameters")
        _parameter_plots(page, header, rows)
    page.section("Points" if not scan else "Steps tried", _points_table(folder, header, rows, engine))
    figures = sorted(folder.glob("*.png"))
    page.section("The study's figures", "".join(image(p, p.name) for p in figures) or
                 '<p class="muted">No figures in this folder.</p>')
    return page
