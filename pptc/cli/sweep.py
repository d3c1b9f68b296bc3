"""``pptc sweep``: run a study's points, or scan for the safe communication step."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import InputError, OutputError
from .common import RAW, positive_seconds

__all__ = ["register", "command"]


def register(sub) -> None:
    w = sub.add_parser("sweep", help="run a study: many independent co-simulations",
                       description="Run the points of a study (a base scenario and the parameters to vary) as "
                                   "independent co-simulations, each in its own process, locally or on a Dask "
                                   "cluster. Points already done are skipped. Exit codes: 0 done (points that "
                                   "failed are recorded in the table), 2 bad input, 130 interrupted.",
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
                        "it keeps the funnel (a geometric grid, then a refinement)")
    w.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    w.add_argument("--no-figures", action="store_true", help="skip the figures")
    w.add_argument("--time-limit", type=float, metavar="SECONDS",
                   help="wall time per point (overrides the study's run.time_limit): a point over it is "
                        "recorded as timed_out and the study goes on")
    w.set_defaults(func=command)


def _study(args):
    from dataclasses import replace

    from ..build import BUILTIN_NAMES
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


def _study_folder(args, study) -> Path:
    out = Path(args.out) if args.out else Path("runs") / study.name
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / ".pptc-write-test").write_text("")
        (out / ".pptc-write-test").unlink()
    except OSError as exc:
        raise OutputError(f"cannot write to the study folder: {exc.strerror or exc}", out) from None
    return out


def command(args) -> int:
    study = _study(args)
    out = _study_folder(args, study)
    try:
        if args.find_max_step:
            _find_max_step(args, study, out)
        else:
            _run_study(args, study, out)
    except KeyboardInterrupt:
        print(f"pptc sweep {study.name}: interrupted; the points done are kept in {out}/points, "
              f"run the same command again to go on", file=sys.stderr)
        return 130
    return 0


def _find_max_step(args, study, out: Path) -> None:
    from ..studies.max_step import find_max_step

    ms = study.max_step
    if not args.quiet:
        print(f"pptc sweep {study.name}: scan of the communication step from {ms['low']:g} to "
              f"{ms['high']:g} s (grid ratio {ms['ratio']:g}, then refined to {ms['resolution']:.3g})")
    result = find_max_step(study, out, quiet=args.quiet, workers=args.workers, scheduler=args.scheduler)
    if args.quiet:
        return
    safe, failing, band = result["safe_step"], result["smallest_failing_step"], result["chaotic_band"]
    print(f"safe step (every step tried up to it keeps the funnel): "
          f"{'-' if safe is None else f'{safe:g} s'}; smallest failing step: "
          f"{'-' if failing is None else f'{failing:g} s'}; "
          f"{result['runs']} runs ({result['reused']} already done)")
    if band:
        print(f"chaotic band: above {failing:g} s these steps kept the funnel too, but are not "
              f"safe: {', '.join(f'{h:g}' for h in band)}")
    if result["note"]:
        print(result["note"])
    print(f"written to {out}/: max_step.json, points.csv")


def _run_study(args, study, out: Path) -> None:
    from ..build import BUILTIN_NAMES
    from ..studies.sweep import run_study

    rows = run_study(study, out, workers=args.workers, scheduler=args.scheduler, quiet=args.quiet,
                     builtin_fmus=BUILTIN_NAMES, figures=not args.no_figures)
    if args.quiet:
        return
    held = sum(1 for r in rows if r["funnel_held"])
    failed = sum(1 for r in rows if r["status"] in ("error", "timed_out", "write_failed"))
    print(f"pptc sweep {study.name}: {len(rows)} points, funnel held in {held}, violated in "
          f"{len(rows) - held - failed}, failed {failed}")
    print(f"written to {out}/: points.csv, figures, points/<id>/summary.json")
