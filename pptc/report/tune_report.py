"""The report of a tune folder (``pptc tune``): convergence, best against start, checks, bounds.

Read from the files the folder has: ``tune.json`` (the best design, the baseline, the budget, the
checks), ``designs.csv`` (every design valued), ``convergence.png``; ``check/`` and ``fresh/``
(the checks' study folders, reported on their own and linked); and, when the folder holds them,
the run folders ``best/`` and ``start/`` (``pptc run tuned.toml --out FOLDER/best`` ...), whose
plots are overlaid. The bounds come from the tuning file named in tune.json, where it is found.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import RunFolderError
from .page import Page, esc, image, number, table
from .plots import COLORS, Line, scatter_plot, time_plot
from .tables import numeric_column, read_table

__all__ = ["tune_page", "tune_sentence", "at_bounds", "OVERLAID"]

OVERLAID = ("start", "best")
"""The run folders inside a tune folder whose plots the report overlays."""


def tune_sentence(s: dict) -> tuple[str, str]:
    """The tune's outcome in one sentence, and its kind."""
    best, base = s.get("best") or {}, s.get("baseline") or {}
    values = ", ".join(f"{k} = {number(v)}" for k, v in (best.get("values") or {}).items())
    holds = best.get("holds")
    check = s.get("check") or {}
    checked = (f"; through the FMUs the funnel and criteria held on {check.get('held')} of {check.get('draws')} "
               f"draws" if check else "; not checked through the FMUs")
    kind = "ok" if holds and (not check or check.get("held") == check.get("draws")) else "bad"
    held = "holds on every draw" if holds else f"does not hold ({best.get('reason')})"
    return kind, (f"Best design {values}: objective {number(best.get('objective'))}, {held}{checked}; the base "
                  f"scenario's design: objective {number(base.get('objective'))}. {s.get('evaluations')} designs in "
                  f"{s.get('generations')} generations ({s.get('stopped')}).")


def _bounds(folder: Path, s: dict) -> dict | None:
    """``{parameter: (low, high, scale)}`` from the tuning file, or None where it is not found."""
    from ..config.tune import load_tune
    from ..errors import PptcError

    name = s.get("tune")
    if not isinstance(name, str):
        return None
    for path in (Path(name), folder.parent / name, folder / Path(name).name):
        if path.is_file():
            try:
                tune = load_tune(path)
            except (PptcError, OSError):
                return None
            return {n: (e.low, e.high, "log" if e.log else "linear") for e in tune.parameters for n in e.parameters}
    return None


def at_bounds(values: dict, bounds: dict, tolerance: float = 0.01) -> list[tuple[str, str]]:
    """The parameters whose value is within ``tolerance`` of the range (in the search's own scale,
    linear or log) from a bound: ``(name, 'low' or 'high')``."""
    out = []
    for name, v in values.items():
        if name not in bounds or not isinstance(v, (int, float)):
            continue
        low, high, scale = bounds[name]
        if scale == "log" and low > 0 and v > 0:
            x = (math.log(v) - math.log(low)) / (math.log(high) - math.log(low))
        else:
            x = (v - low) / (high - low)
        if x <= tolerance or x >= 1 - tolerance:
            out.append((name, "low" if x <= tolerance else "high"))
    return out


def _designs(page: Page, s: dict, folder: Path) -> None:
    if not (folder / "designs.csv").is_file():
        page.add('<p class="muted">No designs.csv in this folder.</p>')
        return
    _, rows = read_table(folder / "designs.csv")
    objective = numeric_column(rows, "objective")
    best, so_far = math.inf, []
    for v in objective:
        best = min(best, v) if math.isfinite(v) else best
        so_far.append(best if math.isfinite(best) else math.nan)
    names = [f"generation {number(r.get('generation'))}{'' if r.get('holds') is True else ', does not hold'}"
             for r in rows]
    positive = all(v > 0 for v in objective if math.isfinite(v))
    page.plot(scatter_plot("Convergence: the objective of every design valued", list(range(1, len(rows) + 1)),
                           {"design": objective, "best so far": so_far}, "design (in the order valued)", "objective",
                           names=names, y_log=positive))


def _comparison(s: dict, bounds) -> str:
    best, base = s.get("best") or {}, s.get("baseline") or {}
    names = list(best.get("values") or {})
    rows = [[n, (s.get("start") or {}).get(n), (base.get("values") or {}).get(n), (best.get("values") or {}).get(n),
             "-" if bounds is None or n not in bounds else f"{number(bounds[n][0])} .. {number(bounds[n][1])} "
                                                           f"({bounds[n][2]})"] for n in names]
    rows.append(["objective", None, base.get("objective"), best.get("objective"), ""])
    rows.append(["holds on every draw", None, base.get("holds"), best.get("holds"), ""])
    for k in sorted(set(best.get("metrics") or {}) | set(best.get("worst") or {})):
        rows.append([f"mean {k}" if k in (best.get("metrics") or {}) else f"worst {k}", None,
                     (base.get("metrics") or {}).get(k), (best.get("metrics") or {}).get(k, (best.get("worst") or {}).get(k)),
                     ""])
    return table(["", "search start", "base scenario", "best", "bounds"], rows)


def _checks(folder: Path, s: dict, written: list) -> str:
    rows: list[list] = []
    for key, what in (("check", "through the FMUs, the tuning draws"), ("fresh", "batch engine, fresh draws")):
        c = s.get(key)
        if not c:
            rows.append([what, "not run", None, None, None, None, ""])
            continue
        sub = folder / str(c.get("folder", key))
        link: tuple[str, str] | str = (f'<a href="{esc(sub.name)}/report.html">{esc(sub.name)}/report.html</a>',
                                       sub.name) if sub.name in written else ""
        rows.append([what, f"held on {c.get('held')} of {c.get('draws')}", c.get("violated"), c.get("failed"),
                     c.get("worst_max_bound_ratio"), c.get("engine"), link])
    return table(["check", "funnel and criteria", "violated", "failed", "worst max |e1|/edge", "engine", "report"],
                 rows)


def _overlay(page: Page, folder: Path) -> None:
    from ..results.runfolder import load_run
    from .run_report import loops_of

    runs = []
    for name in OVERLAID:
        try:
            run = load_run(folder / name)
        except RunFolderError:
            continue
        loops = loops_of(folder / name, run)
        if loops and len(run.time) >= 2:
            runs.append((name, run, loops[0][1]))
    if len(runs) < 2:
        page.add('<p class="muted">No run folders <code>start/</code> and <code>best/</code> in this folder to '
                 "overlay (docs/reports.md says how to run them).</p>")
        return
    for key, what in (("e1", "Tracking error e1"), ("v", "Control input v"), ("y", "Output y")):
        for i, (name, run, sig) in enumerate(runs):
            col = sig.get(key)
            if col not in run.variables:
                break
        else:
            t = runs[0][1].time
            lines = [Line(f"{key}, {name}", _on(t, run.time, run.variables[sig[key]]), COLORS[i])
                     for i, (name, run, sig) in enumerate(runs)]
            page.plot(time_plot(f"{what}: the start design against the best", t, lines, key))


def _on(t, time, y):
    """``y`` over ``time`` at the times ``t`` (NaN past its end): runs of different lengths overlaid."""
    import numpy as np

    out = np.interp(t, time, y)
    out[t > time[-1]] = np.nan
    return out


def tune_page(folder, written=()) -> Page:
    """The report of a tune folder; ``written``: the names of its sub-folders reported already."""
    folder = Path(folder)
    try:
        s = json.loads((folder / "tune.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise RunFolderError(f"cannot read: {getattr(exc, 'strerror', None) or exc}", folder / "tune.json") from None
    if not isinstance(s, dict):
        raise RunFolderError("is not a JSON object", folder / "tune.json")
    page = Page(f"pptc tune {folder.name}")
    kind, sentence = tune_sentence(s)
    page.add(f"<h1>Tune {esc(folder.name)}</h1><p class='muted'>{esc(folder)}</p>"
             f'<p class="status {kind}" id="status">{esc(sentence)}</p>')
    bounds = _bounds(folder, s)
    ended = at_bounds((s.get("best") or {}).get("values") or {}, bounds or {})
    page.section("Best design and the start", _comparison(s, bounds))
    edge = ("<p>Parameters that ended at a bound (widen it): " + ", ".join(f"<b>{esc(n)}</b> at its {w} bound"
                                                                          for n, w in ended) + "</p>") if ended else \
        ("<p>No parameter ended at a bound.</p>" if bounds is not None else
         f"<p class='muted'>The tuning file {esc(s.get('tune'))} is not found: the bounds are unknown.</p>")
    page.add(edge)
    page.section("Convergence")
    _designs(page, s, folder)
    page.section("Checks", _checks(folder, s, list(written)))
    page.section("The start design against the best")
    _overlay(page, folder)
    page.section("Figures", image(folder / "convergence.png", "convergence.png") or
                 '<p class="muted">No convergence.png in this folder.</p>')
    return page
