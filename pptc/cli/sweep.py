"""``pptc sweep``: run a study's points, or scan for the safe communication step."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import (EXIT_ENVIRONMENT, EXIT_FMU_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, InputError,
                      StudyFailedError)
from . import report
from .common import RAW, positive_seconds, writable_folder

__all__ = ["register", "command"]


def register(sub) -> None:
    w = sub.add_parser("sweep", help="run a study: many independent co-simulations",
                       description="Run the points of a study (a base scenario and the parameters to vary) as "
                                   "independent co-simulations, each in its own process, locally or on a Dask "
                                   "cluster. Every parameter the study names is checked against the FMUs before "
                                   "any point runs. Points already done are skipped. Exit codes: "
                                   f"{EXIT_OK} done (points that failed are recorded in the table), {EXIT_USAGE} "
                                   f"bad input (nothing run), {EXIT_FMU_FAILED} every point failed (the table is "
                                   f"written), {EXIT_ENVIRONMENT} environment not supported (nothing run), "
                                   f"{EXIT_INTERRUPTED} interrupted.",
                       epilog="examples:\n  pptc sweep scenarios/study-robustness-example1.toml --workers 2\n"
                              "  pptc sweep scenarios/study-robustness-example2.toml --find-max-step\n"
                              "  pptc sweep STUDY.toml --scheduler tcp://10.0.0.5:8786",
                       formatter_class=RAW)
    w.add_argument("study", metavar="STUDY", help="study file (TOML)")
    w.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the number of cores)")
    w.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask distributed cluster")
    w.add_argument("--out", metavar="DIR", help="study folder (default runs/<study name>/)")
    w.add_argument("--find-max-step", action="store_true",
                   help="find the safe communication step: the largest one such that every step tried up to "
                        "it keeps the funnel and meets the study's [criteria] (a geometric grid, then a "
                        "refinement)")
    w.add_argument("--engine", choices=("fmu", "batch"),
                   help="how the points run (overrides the study's run.engine): fmu, each a co-simulation of "
                        "the FMUs (the reference; the default), or batch, many points at once as numpy arrays "
                        "(the project's own plant and controller only; otherwise the FMU engine, saying why)")
    w.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    w.add_argument("--no-figures", action="store_true", help="skip the figures")
    report.add_option(w)
    w.add_argument("--time-limit", type=float, metavar="SECONDS",
                   help="wall time per point (overrides the study's run.time_limit): a point over it is "
                        "recorded as timed_out and the study goes on")
    w.set_defaults(func=command)


def _study(args):
    from dataclasses import replace

    from ..fmubuild import BUILTIN_NAMES
    from ..config.study import load_study

    study = load_study(args.study, BUILTIN_NAMES)
    if args.workers is not None and not 1 <= args.workers <= 1024:
        raise InputError(f"--workers {args.workers}: must be in 1..1024")
    if positive_seconds(args.time_limit, "--time-limit") is not None:
        study = replace(study, time_limit=args.time_limit)
    if args.scheduler:
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            raise InputError("--scheduler needs dask.distributed: pip install -e \".[dask]\"") from None
    return study


def command(args) -> int:
    from ..fmubuild import BUILTIN_NAMES
    from ..runner.outdir import folder_lock
    from ..studies.check import check_parameters

    study = _study(args)
    known = check_parameters(study, BUILTIN_NAMES)      # before any folder is made or point run
    out = writable_folder(args.out, study.name, "study")
    failure = None
    try:
        with folder_lock(out, "sweep"):         # one sweep or tune writes a folder at a time
            try:
                if args.find_max_step:
                    _find_max_step(args, study, out, known)
                else:
                    _run_study(args, study, out, known)
            except StudyFailedError as exc:     # the table is written: so is its report
                failure = exc
    except KeyboardInterrupt:
        if getattr(args, "ran_on", "fmu") == "batch":
            print(f"pptc sweep {study.name}: interrupted; the points of the chunks done are in {out}/points.csv "
                  f"(the batch engine runs every point again next time)", file=sys.stderr)
        else:
            print(f"pptc sweep {study.name}: interrupted; the points done are kept in {out}/points, "
                  f"run the same command again to go on", file=sys.stderr)
        return EXIT_INTERRUPTED
    report.after(args, out, "sweep")
    if failure is not None:
        raise failure
    return EXIT_OK


def _all_failed(study, rows, what: str):
    """A StudyFailedError when every row failed (none gave a result), naming the first message."""
    from ..studies.sweep import FAILED

    if rows and all(r["status"] in FAILED for r in rows):
        first = " ".join(str(rows[0].get("message") or rows[0]["status"]).split())
        return StudyFailedError(f"all {len(rows)} {what} failed, none gave a result (the first: {first})",
                                study.source)
    return None


def _find_max_step(args, study, out: Path, known) -> None:
    from ..studies.max_step import find_max_step

    ms = study.max_step
    if (args.engine or study.engine) == "batch" and not args.quiet:
        print(f"pptc sweep {study.name}: --find-max-step runs on the FMU engine (each step tried is one point: "
              f"nothing to batch)", file=sys.stderr)
    if not args.quiet:
        print(f"pptc sweep {study.name}: scan of the communication step from {ms['low']:g} to "
              f"{ms['high']:g} s (grid ratio {ms['ratio']:g}, then refined to {ms['resolution']:.3g})")
    result = find_max_step(study, out, quiet=args.quiet, workers=args.workers, scheduler=args.scheduler,
                           figures=not args.no_figures, known=known)
    failure = _all_failed(study, result["evaluations"], "steps tried")
    if not args.quiet:
        _print_scan(result, study, out)
    if failure is not None:
        raise failure


def _print_scan(result: dict, study, out: Path) -> None:
    safe, failing, band = result["safe_step"], result["smallest_failing_step"], result["chaotic_band"]
    keeps = "keeps the funnel and meets the criteria" if study.criteria else "keeps the funnel"
    why = f" ({', '.join(result['failed_at_smallest_failing_step'])})" if failing is not None else ""
    print(f"safe step (every step tried up to it {keeps}): "
          f"{'-' if safe is None else f'{safe:g} s'}; smallest failing step: "
          f"{'-' if failing is None else f'{failing:g} s'}{why}; "
          f"{result['runs']} runs ({result['reused']} already done)")
    if band:
        print(f"chaotic band: above {failing:g} s these steps held too, but are not "
              f"safe: {', '.join(f'{h:g}' for h in band)}")
    if result["note"]:
        print(result["note"])
    print(f"written to {out}/: {', '.join(result['written'])}")


def _run_study(args, study, out: Path, known) -> None:
    from ..studies.sweep import FAILED, run_study

    args.ran_on = "fmu" if args.find_max_step else (args.engine or study.engine)

    def say(line):                  # the batch engine cannot run this study: it runs on the FMUs
        args.ran_on = "fmu"
        print(f"pptc sweep {line}", file=sys.stderr)
    done = run_study(study, out, workers=args.workers, scheduler=args.scheduler, quiet=args.quiet,
                     figures=not args.no_figures, known=known, engine=args.engine, say=say)
    rows = done.rows
    failure = _all_failed(study, rows, "points")
    if not args.quiet:
        held = sum(1 for r in rows if r["funnel_held"])
        failed = sum(1 for r in rows if r["status"] in FAILED)
        criteria = (f"; criteria held in {sum(1 for r in rows if r.get('criteria_held'))}"
                    if study.criteria else "")
        print(f"pptc sweep {study.name}: {len(rows)} points ({done.engine} engine), funnel held in {held}, "
              f"violated in {len(rows) - held - failed}, failed {failed}{criteria}")
        if done.removed:
            print(f"removed the folders of {done.removed} failed points that are no longer points of the study")
        names = [p.name for p in done.written] + (["points/<id>/summary.json"] if rows and done.engine == "fmu"
                                                  else [])
        print(f"written to {out}/: {', '.join(names) or 'nothing'}")
    if failure is not None:
        raise failure
