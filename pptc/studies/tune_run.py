"""``pptc tune`` from start to end: the search, the files, the final check through the FMUs.

1. The base scenario's own design (its values of the tuned parameters) is valued on the draws, for
   comparison (``baseline`` in tune.json); then the search (:func:`pptc.studies.tune.search`) from
   the start design (the FMUs' defaults, or each ``start``). Both are journaled as they go
   (``journal.jsonl``, :mod:`pptc.studies.tune_journal`): interrupted, the search keeps what it
   evaluated (the journal, and ``designs.csv`` so far), and the same command resumes it to the same
   result as an uninterrupted search.
2. ``tuned.toml``, ``designs.csv``, ``best.csv``, ``convergence.png`` (:mod:`pptc.studies.tune_outputs`).
3. The check: ``check.toml`` (tuned.toml on every draw) runs on the FMU engine into ``check/``; its
   outcome is the command's: every draw ``ok`` inside the funnel and within the criteria, or not.
   ``fresh.toml`` (fresh draws from the same ranges) runs on the batch engine into ``fresh/``.
4. ``tune.json``: the best design and its value, the baseline's, the budget used, both checks.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
from types import SimpleNamespace
from dataclasses import dataclass, field
from pathlib import Path

from ..fmubuild import BUILTIN_NAMES
from ..config.study import load_study
from ..errors import EXIT_BOUND_VIOLATED, EXIT_FMU_FAILED, EXIT_OK
from ..results.files import write_file
from ..runner.outdir import folder_lock
from .sweep import FAILED, run_study
from .tune import PENALTY, evaluate_designs, journal_values, search
from .tune_defaults import at_bounds
from .tune_journal import Journal, fingerprint
from .tune_pool import TunePool
from .tune_outputs import write_check_study, write_designs, write_tuned_scenario

__all__ = ["TuneRun", "run_tune", "FRESH_SEED_OFFSET"]

FRESH_SEED_OFFSET = 1_000_003
"""The fresh draws' seed: the tuning draws' seed plus this."""


@dataclass
class TuneRun:
    """What :func:`run_tune` did."""

    exit_code: int
    summary: dict
    written: list = field(default_factory=list)


def _check(study_path: Path, out: Path, engine: str, workers: int, figures: bool) -> dict:
    study = load_study(study_path, BUILTIN_NAMES)
    done = run_study(study, out, workers=workers, quiet=True, figures=figures, engine=engine)
    rows = done.rows
    held = [r for r in rows if r["funnel_held"] and r.get("criteria_held", True)]
    return {"study": study_path.name, "folder": out.name, "engine": done.engine, "draws": len(rows),
            "held": len(held), "violated": sum(1 for r in rows if r["status"] == "bound_violated"),
            "failed": sum(1 for r in rows if r["status"] in FAILED),
            "worst_max_bound_ratio": max((r["max_bound_ratio"] or 0.0 for r in rows), default=None)}


def _baseline(ctx, pool, journal) -> dict:
    """The base scenario's own design (its values, else the FMUs' defaults), valued on the draws."""
    values = {}
    for entry in ctx.tune.parameters:
        for name in entry.parameters:
            inst, _, var = name.partition(".")
            given = next(i for i in ctx.scenario.instances if i.name == inst).parameters.get(var)
            values[name] = float(given) if given is not None else ctx.defaults[name]
    held = journal_values(journal, "baseline", [values])
    value = held[0] if held is not None else evaluate_designs(ctx, [values], pool)[0]
    assert value is not None                    # no deadline: every design is valued
    if held is None:
        journal.record("baseline", [values], [dataclasses.asdict(value)])
    return {"values": values, "objective": value.objective, "holds": value.holds, "reason": value.reason,
            "metrics": value.metrics}


def _search(ctx, out_dir: Path, workers: int, scheduler, progress, evaluations, seconds):
    """The baseline and the search, journaled (:mod:`pptc.studies.tune_journal`): ``(baseline, result,
    journal)``. Interrupted (``KeyboardInterrupt``) or failed, it writes ``designs.csv`` of the designs
    evaluated so far (a ``KeyboardInterrupt``'s ``kept`` says ``(generations, designs)`` kept)."""
    history: list = []
    journal = None
    try:
        with TunePool(workers, scheduler) as pool:          # a scheduler it cannot reach: before anything is written
            journal = Journal(out_dir, fingerprint(ctx))
            if journal.set_aside:                   # the folder held another tuning: its files go
                _remove(out_dir, RESULTS)
            baseline = _baseline(ctx, pool, journal)
            result = search(ctx, pool, progress or (lambda *a: None), evaluations, seconds, history, journal)
    except BaseException as exc:            # interrupted, or a worker died: what was evaluated is kept
        if history:
            write_designs(out_dir, SimpleNamespace(history=history), _names(ctx), ctx.tune.objective)
        if isinstance(exc, KeyboardInterrupt):
            exc.kept = (max(0, journal.batches - 1) if journal else 0, len(history))  # type: ignore[attr-defined]
        raise
    return baseline, result, journal


RESULTS = ("tuned.toml", "tune.json", "designs.csv", "best.csv", "convergence.png", "check.toml", "fresh.toml",
           "check", "fresh")
"""What a tuning writes into its folder besides the journal."""


def _content(path: Path) -> bytes | None:
    try:
        return path.read_bytes()
    except OSError:
        return None


def _remove(out_dir: Path, names) -> None:
    """Remove these files and folders of ``out_dir`` (a link itself, never what it points to)."""
    for name in names:
        path = out_dir / name
        if path.is_symlink() or path.is_file():
            path.unlink()
        elif path.is_dir():
            shutil.rmtree(path)


def _names(ctx) -> list:
    return [n for e in ctx.tune.parameters for n in e.parameters]


def run_tune(ctx, out_dir: Path, workers: int = 1, command: str = "pptc tune", progress=None, check: bool = True,
             figures: bool = True, evaluations: int | None = None, seconds: float | None = None,
             scheduler: str | None = None) -> TuneRun:
    """Search, write the files and check (module docstring); ``progress(generation, best, evaluations)``.

    The search resumes from the folder's ``journal.jsonl`` (:mod:`pptc.studies.tune_journal`): the
    batches it holds are read back, not run again. ``scheduler``: the address of a Dask scheduler whose
    workers run the search's chunks (the checks run here).

    Raises
    ------
    pptc.errors.OutputError
        Another pptc tune or sweep is writing ``out_dir`` now (:func:`pptc.runner.outdir.folder_lock`).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with folder_lock(out_dir, "tune"):
        return _tune(ctx, out_dir, workers, command, progress, check, figures, evaluations, seconds, scheduler)


def _tune(ctx, out_dir: Path, workers: int, command: str, progress, check: bool, figures: bool,
          evaluations: int | None, seconds: float | None, scheduler: str | None) -> TuneRun:
    began = time.monotonic()
    baseline, result, journal = _search(ctx, out_dir, workers, scheduler, progress, evaluations, seconds)
    before = _content(out_dir / "tuned.toml")
    written = [write_tuned_scenario(ctx, result, out_dir, command)]
    if written[0].read_bytes() != before:
        _remove(out_dir, ("check", "fresh", "fresh-fmu"))   # their points ran another tuned.toml: never reused
    written += write_designs(out_dir, result, _names(ctx), ctx.tune.objective)
    if figures:
        from ..figures.tune_figure import write_convergence_figure

        written.append(write_convergence_figure(out_dir / "convergence.png",
                                                [(v.objective, v.holds) for _, v in result.history], PENALTY,
                                                f"pptc tune {ctx.tune.name}"))
    fresh_seed = ctx.tune.study.blocks[0].seed + FRESH_SEED_OFFSET
    written += [write_check_study(ctx, out_dir, "check"), write_check_study(ctx, out_dir, "fresh", fresh_seed),
                *([write_check_study(ctx, out_dir, "fresh-fmu", fresh_seed, samples=ctx.tune.fmu_draws)]
                  if ctx.tune.fmu_draws else [])]
    best = result.best
    summary = {"tune": str(ctx.tune.source), "seed": ctx.tune.seed, "command": command,
               "best": {"values": best.values, "objective": best.objective, "holds": best.holds,
                        "reason": best.reason, "metrics": best.metrics, "worst": best.worst},
               "baseline": baseline, "start": result.start, "generations": result.generations,
               "evaluations": result.evaluations, "search_s": round(result.seconds, 3), "stopped": result.stopped,
               "note": result.note, "resumed": {"designs": result.replayed, "set_aside": journal.set_aside},
               "draws": len(ctx.draws), "check": None, "fresh": None, "fresh_fmu": None,
               "criteria": dict(ctx.tune.study.criteria), "at_bound": at_bounds(ctx.tune.parameters, best.values)}
    exit_code = EXIT_OK if best.holds else EXIT_BOUND_VIOLATED
    if check and best.holds:
        summary["fresh"] = _check(out_dir / "fresh.toml", out_dir / "fresh", "batch", workers, figures)
        if ctx.tune.fmu_draws:
            summary["fresh_fmu"] = _check(out_dir / "fresh-fmu.toml", out_dir / "fresh-fmu", "fmu", workers, figures)
        summary["check"] = _check(out_dir / "check.toml", out_dir / "check", "fmu", workers, figures)
        c = summary["check"]
        exit_code = EXIT_OK if c["held"] == c["draws"] else EXIT_FMU_FAILED if c["failed"] else EXIT_BOUND_VIOLATED
    summary["wall_s"] = round(time.monotonic() - began, 3)
    written.append(write_file(out_dir / "tune.json", json.dumps(summary, indent=2, default=float) + "\n"))
    return TuneRun(exit_code, summary, written)
