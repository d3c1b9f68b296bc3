"""The report of one run folder: status, metrics, criteria, provenance and the time plots.

Read from the files the folder has: ``summary.json`` and ``results.csv`` (required),
``provenance.json`` (the loops, units, parameters, versions and FMU hashes; a folder from before
provenance existed falls back on its ``scenario.toml`` for the loops, else plots every column).
"""

from __future__ import annotations

import csv
from pathlib import Path

from ..results.runfolder import load_run
from ..results.summary import LOOP_METRICS
from .page import Page, esc, number, table
from .plots import Line, time_plot

__all__ = ["run_page", "status_sentence", "loops_of"]

_SUCCESS = ("ok", "terminated")


def status_sentence(s: dict) -> tuple[str, str]:
    """The run's outcome and its reason in one sentence, and its kind (``ok``, ``bad``, ``warn``)."""
    status, t_end, message = str(s.get("status")), s.get("t_end"), " ".join(str(s.get("message") or "").split())
    at = f"t = {number(t_end, 6)} s" if t_end is not None else "the start"
    ratio = s.get("max_bound_ratio")
    if status == "ok":
        return "ok", (f"The run ended ok at {at}: the tracking error stayed inside its funnel (max |e1|/edge "
                      f"{number(ratio)}).")
    if status == "bound_violated":
        when = s.get("violation_time")
        return "bad", (f"The bound was violated at t = {number(when if when is not None else t_end, 6)} s: "
                       f"|e1| reached the band edge (max |e1|/edge {number(ratio)}). {message}").strip()
    if status == "error":
        where = (f"instance {s['failed_instance']!r}" if s.get("failed_instance") else "an FMU") + \
            (f", call {s['failed_call']}" if s.get("failed_call") else "")
        if s.get("failed_at_initialization"):
            return "bad", f"The run did not start: {where} refused its initialization: {message}"
        return "bad", f"The run failed at {at} in {where}: {message}"
    words = {"terminated": "An FMU ended the simulation", "timed_out": "The run reached its time limit",
             "interrupted": "The run was interrupted", "write_failed": "The results could not be written"}
    kind = "ok" if status in _SUCCESS else "warn"
    return kind, f"{words.get(status, f'The run ended {status}')} at {at}. {message}".strip()


def loops_of(folder: Path, run) -> list[tuple[str, dict]]:
    """The analysis loops ``(label, signals)``: provenance.json's, else the folder's scenario.toml's."""
    loops = run.provenance.get("analysis")
    if isinstance(loops, list):
        try:
            return [(str(a["label"]), dict(a["signals"])) for a in loops]
        except (TypeError, KeyError, ValueError):
            return []
    if (folder / "scenario.toml").is_file():
        from ..config.scenario import load_scenario
        from ..errors import PptcError

        try:
            return [(a.label, dict(a.signals)) for a in load_scenario(folder / "scenario.toml").analysis]
        except (PptcError, OSError, TypeError, ValueError):
            return []
    return []


def read_run(folder: Path):
    """The run folder as :func:`pptc.results.load_run` reads it, results.csv parsed by numpy when
    every cell is a number (about ten times faster for a long run; floats are parsed exactly); any
    other folder (a String column, a header only, a damaged file) goes through ``load_run``."""
    import io
    import json

    import numpy as np

    from ..errors import EXIT_CODES
    from ..results.runfolder import RunResult

    try:
        header, _, body = (folder / "results.csv").read_text(encoding="utf-8").partition("\n")
        names = header.strip().split(",")
        if not body.strip() or names[0] != "time":
            raise ValueError("not for the fast path")
        data = np.loadtxt(io.StringIO(body), delimiter=",", dtype=float, ndmin=2)
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        prov = folder / "provenance.json"
        provenance = json.loads(prov.read_text(encoding="utf-8")) if prov.is_file() else {}
        if data.shape[1] != len(names) or not isinstance(summary, dict) or not isinstance(provenance, dict) or \
                summary.get("failed_at_initialization") or not isinstance(summary.get("loops", {}), dict):
            raise ValueError("not for the fast path")
    except (OSError, ValueError, UnicodeDecodeError, RecursionError):
        return load_run(folder)
    columns = {name: data[:, j].copy() for j, name in enumerate(names)}
    return RunResult(summary.get("status"), EXIT_CODES.get(str(summary.get("status")), 4), summary, provenance,
                     columns, folder)


def _metrics(s: dict) -> str:
    loops = s.get("loops") if isinstance(s.get("loops"), dict) else {}
    run_rows = [[k, s.get(k)] for k in ("status", "t_end", "steps", "rows", "wall_s") if k in s]
    text = table(["run", "value"], run_rows)
    if loops:
        labels = list(loops)
        rows = [[m] + [loops[label].get(m) for label in labels] for m in LOOP_METRICS]
        text += table(["metric"] + [f"loop {label}" for label in labels], rows)
    return text


def _point_criteria(folder: Path) -> dict | None:
    """A study point's row of its study's points.csv (``<study>/points/<id>/``), or None."""
    table_path = folder.parent.parent / "points.csv"
    if folder.parent.name != "points" or not table_path.is_file():
        return None
    try:
        with open(table_path, newline="", encoding="utf-8") as f:
            return next((row for row in csv.DictReader(f) if row.get("point") == folder.name), None)
    except (OSError, csv.Error):
        return None


def _criteria(folder: Path, s: dict) -> str:
    rows, classes = [], []
    for label, m in (s.get("loops") or {}).items():
        ratio, when = m.get("max_bound_ratio"), m.get("violation_time")
        held = when is None and ratio is not None and ratio < 1.0 and s.get("status") in _SUCCESS
        rows.append([f"funnel, loop {label}", "held" if held else "failed",
                     f"max |e1|/edge {number(ratio)}" + ("" if when is None else f", left at t = {number(when, 6)} s")])
        classes.append("held" if held else "failed")
    point = _point_criteria(folder)
    if point is not None and point.get("criteria_held") not in (None, ""):
        held = point["criteria_held"] == "True"
        rows.append(["the study's [criteria]", "held" if held else "failed", point.get("criteria_failed") or ""])
        classes.append("held" if held else "failed")
    if not rows:
        return '<p class="muted">No analysis loop: no funnel to judge.</p>'
    return table(["criterion", "outcome", "detail"], rows, row_classes=classes)


def _provenance(p: dict, s: dict) -> str:
    if not p:
        return '<p class="muted">No provenance.json in this folder (a run that did not start, or one from ' \
               'before pptc wrote it).</p>'
    sc = p.get("scenario") or {}
    command = p.get("command")
    text = table(["", ""], [["scenario", sc.get("name", s.get("scenario"))], ["source", sc.get("source", "")],
                            ["command", " ".join(command) if isinstance(command, list) else command],
                            ["created", p.get("created", "")], ["cwd", p.get("cwd", "")]])
    text += "<h3>Versions</h3>" + table(["package", "version"], list((p.get("versions") or {}).items()))
    fmus = p.get("fmus") or {}
    text += "<h3>FMUs</h3>" + table(["instance", "model", "SHA-256", "path"], [
        [k, v.get("model_name", ""), v.get("sha256", ""), v.get("path", "")] for k, v in fmus.items()])
    for inst, values in (p.get("parameters") or {}).items():
        text += (f"<details><summary>parameters of {esc(inst)} ({len(values)})</summary>"
                 + table(["parameter", "value"], list(values.items())) + "</details>")
    return text


def _column(run, name):
    if not name or name not in run.variables:
        return None
    y = run.variables[name]
    return y if y.dtype.kind == "f" else None


def _limits(run, sig: dict) -> list:
    """The actuator's limits (v_min, v_max of the plant instance that outputs aleph), as levels."""
    inst = str(sig.get("aleph") or "").partition(".")[0]
    params = (run.provenance.get("parameters") or {}).get(inst) or {}
    return [(params[k], k) for k in ("v_min", "v_max") if isinstance(params.get(k), (int, float))]


def _loop_plots(page: Page, run, label: str, sig: dict, x_range, marks, title: str) -> None:
    t, col = run.time, (lambda key: _column(run, sig.get(key)))
    plots: list[tuple[str, list[Line], str, list]] = []
    lines = [Line("y_r", col("yr"), "#d62728", "dashed")] if col("yr") is not None else []
    lines += [Line("y", col("y"), "#1f77b4")] if col("y") is not None else []
    plots.append(("Output y and reference y_r", lines, "y, y_r", []))
    funnel = [Line(n, col(k), "#d62728", "dashed", 1.0) for n, k in (("band upper", "band_upper"),
                                                                     ("band lower", "band_lower")) if col(k) is not None]
    plots.append(("Tracking error e1 in its funnel", ([Line("e1", col("e1"), "#1f77b4", width=1.0)]
                                                      if col("e1") is not None else []) + funnel, "e1", []))
    inst = str(sig.get("aleph") or "").partition(".")[0]
    applied = _column(run, f"{inst}.v_applied")
    v_lines = ([Line("v commanded", col("v"), "#2ca02c", width=1.0)] if col("v") is not None else []) + \
        ([Line("v applied", applied, "#ff7f0e", width=1.0)] if applied is not None else [])
    plots.append(("Control input v", v_lines, "v", _limits(run, sig)))
    plots.append(("Hysteresis output aleph", [Line("aleph", col("aleph"), "#9467bd", width=1.0)]
                  if col("aleph") is not None else [], "aleph", []))
    for group, name, what in (("states", "x", "States"), ("theta_norms", "|theta|", "Parameter-estimate norms")):
        names = [n for n in (sig.get(group) or []) if _column(run, n) is not None]
        plots.append((what, [Line(f"{name}{i}" if group == "states" else f"|theta{i}|", _column(run, n))
                             for i, n in enumerate(names, start=1)], what.lower(), []))
    for heading, lines, y_label, levels in plots:
        if lines:
            page.plot(time_plot(f"{heading}{title}", t, lines, y_label, x_range, marks, levels))


def _all_columns(page: Page, run, x_range, marks) -> None:
    names = [n for n in run.variables if _column(run, n) is not None]
    for name in names[:12]:
        page.plot(time_plot(name, run.time, [Line(name, run.variables[name])], name, x_range, marks))


def run_page(folder) -> Page:
    """The report of a run folder (:func:`pptc.results.load_run` reads it)."""
    from bokeh.models import Range1d

    folder = Path(folder)
    run = read_run(folder)
    s = run.summary
    page = Page(f"pptc run {s.get('scenario') or folder.name}")
    kind, sentence = status_sentence(s)
    page.add(f"<h1>Run {esc(s.get('scenario') or folder.name)}</h1><p class='muted'>{esc(folder)}</p>"
             f'<p class="status {kind}" id="status">{esc(sentence)}</p>')
    page.section("Summary metrics", _metrics(s))
    page.section("Criteria", _criteria(folder, s))
    loops = loops_of(folder, run)
    page.section("Time plots", "" if len(run.time) >= 2 else '<p class="muted">Fewer than 2 rows: nothing to '
                                                              "plot.</p>")
    if len(run.time) >= 2:
        t = run.time
        x_range = Range1d(start=float(t[0]), end=float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
        when = s.get("violation_time")
        marks = [(when, f"bound violated, t = {when:.4g} s")] if isinstance(when, (int, float)) else []
        drawn = page.plots
        for label, sig in loops:
            _loop_plots(page, run, label, sig, x_range, marks, f" ({label})" if len(loops) > 1 else "")
        if page.plots == drawn:
            _all_columns(page, run, x_range, marks)
    page.section("Provenance", _provenance(run.provenance, s))
    return page

