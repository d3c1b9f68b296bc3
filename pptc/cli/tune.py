"""``pptc tune``: find a design's gains on the batch engine, then check it through the FMUs."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import (EXIT_BOUND_VIOLATED, EXIT_ENVIRONMENT, EXIT_FMU_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE,
                      InputError)
from . import report
from .common import RAW, positive_seconds, writable_folder

__all__ = ["register", "command"]


def register(sub) -> None:
    t = sub.add_parser("tune", help="find a design: search gains on every draw of the plant, check through the FMUs",
                       description="Search the parameters a tuning file names (bounds, linear or log) for the lowest "
                                   "objective (a weighted sum of summary metrics) on every draw of the plant's "
                                   "robustness set, with differential evolution, every generation one batch "
                                   "(the batch engine). Writes tuned.toml (runnable with pptc run), designs.csv, "
                                   "best.csv, convergence.png and tune.json, then checks the tuned design through "
                                   "the FMU co-simulation on every draw (check/) and on the batch engine on fresh "
                                   f"draws (fresh/). Exit codes: {EXIT_OK} the tuned design holds on every draw "
                                   f"through the FMUs, {EXIT_BOUND_VIOLATED} no design found that holds, or the "
                                   f"check broke the funnel or a criterion, {EXIT_FMU_FAILED} a check run failed, "
                                   f"{EXIT_USAGE} bad input (nothing run), {EXIT_ENVIRONMENT} environment not "
                                   f"supported (nothing run), {EXIT_INTERRUPTED} interrupted (Ctrl-C or SIGTERM: the "
                                   "generations evaluated are kept in journal.jsonl, and the same command resumes "
                                   "the search).",
                       epilog="examples:\n  pptc tune scenarios/tune-example4.toml --workers 2\n"
                              "  pptc tune scenarios/tune-example2.toml --seconds 60 --no-check\n"
                              "  pptc tune TUNE.toml --scheduler tcp://10.0.0.5:8786",
                       formatter_class=RAW)
    t.add_argument("tuning", metavar="TUNE", help="tuning file (TOML)")
    t.add_argument("--out", metavar="DIR", help="folder for the results (default runs/<tuning name>/)")
    t.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the number of cores)")
    t.add_argument("--scheduler", metavar="ADDRESS",
                   help="run each generation's chunks on an existing Dask distributed cluster (the checks run here)")
    t.add_argument("--evaluations", type=int, metavar="N", help="designs to evaluate at most (overrides budget.evaluations)")
    t.add_argument("--seconds", type=float, metavar="S", help="search time at most (overrides budget.seconds)")
    t.add_argument("--no-check", action="store_true", help="skip the checks of the tuned design (FMUs, fresh draws)")
    t.add_argument("--no-figures", action="store_true", help="skip convergence.png and the checks' figures")
    t.add_argument("--quiet", action="store_true", help="no progress and no summary")
    report.add_option(t)
    t.set_defaults(func=command)


def _progress(args, tune):
    if args.quiet:
        return None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(desc=f"tune {tune.name}", unit="gen", total=None)

        def show(generation, best, evaluations):
            bar.update(1)
            bar.set_postfix_str(f"best {best.objective:.4g}{'' if best.holds else ' (none holds)'}, {evaluations} designs")
        return show

    def say(generation, best, evaluations):
        if generation % 5 == 0:
            print(f"pptc tune {tune.name}: generation {generation}, {evaluations} designs, best "
                  f"{best.objective:.6g}{'' if best.holds else ' (none holds yet)'}", file=sys.stderr)
    return say


def command(args) -> int:
    import os

    from ..fmubuild import BUILTIN_NAMES
    from ..config.tune import load_tune
    from ..studies.tune import check_tune
    from ..studies.tune_run import run_tune

    tune = load_tune(args.tuning, BUILTIN_NAMES)
    if args.workers is not None and not 1 <= args.workers <= 1024:
        raise InputError(f"--workers {args.workers}: must be in 1..1024")
    if args.evaluations is not None and not 1 <= args.evaluations <= 1_000_000:
        raise InputError(f"--evaluations {args.evaluations}: must be in 1..1000000")
    seconds = positive_seconds(args.seconds, "--seconds")
    if args.scheduler:
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            raise InputError("--scheduler needs dask.distributed: pip install -e \".[dask]\"") from None
    ctx = check_tune(tune, BUILTIN_NAMES)           # before any folder is made or design run
    out = writable_folder(args.out, tune.name, "tuning")
    line = " ".join(["pptc", "tune"] + sys.argv[2:]) if len(sys.argv) > 1 and sys.argv[1] == "tune" else "pptc tune"
    try:
        done = run_tune(ctx, out, args.workers or os.cpu_count() or 1, line, _progress(args, tune),
                        check=not args.no_check, figures=not args.no_figures, evaluations=args.evaluations,
                        seconds=seconds, scheduler=args.scheduler)
    except KeyboardInterrupt as exc:
        generations, designs = getattr(exc, "kept", (0, 0))
        plural = "" if generations == 1 else "s"
        print(f"pptc tune {tune.name}: interrupted; kept the {generations} generation{plural} evaluated "
              f"({designs} designs) in {out}/journal.jsonl and designs.csv: the same command resumes the search "
              f"(same seed, same result)", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not args.quiet:
        _print(done.summary, tune, out)
    report.after(args, out, "tune")
    return done.exit_code


def _print(s: dict, tune, out: Path) -> None:
    best, base = s["best"], s["baseline"]
    values = ", ".join(f"{k} = {v:.4g}" for k, v in best["values"].items())
    print(f"pptc tune {tune.name}: {s['evaluations']} designs in {s['generations']} generations, {s['search_s']:.1f} s "
          f"({s['stopped']}), each on {s['draws']} draws")
    if s.get("note"):
        print(f"  {s['note']}")
    resumed = s.get("resumed") or {}
    if resumed.get("designs"):
        print(f"  resumed: {resumed['designs']} designs read back from journal.jsonl, not run again")
    if resumed.get("set_aside"):
        print("  the folder's journal.jsonl was of another tuning (or other versions): started anew")
    print(f"  best: {values}: objective {best['objective']:.6g}" + ("" if best["holds"] else f" (does not hold: "
                                                                     f"{best['reason']})"))
    if not best["holds"]:
        print("  no design held on every draw: tuned.toml has the one that held longest (widen the bounds, "
              "raise the budget, or start elsewhere)")
    for found in s.get("at_bound") or []:
        print(f"  {found['advice']}")
    print(f"  the base scenario's design: objective {base['objective']:.6g}" +
          ("" if base["holds"] else f" (does not hold: {base['reason']})"))
    for key, what in (("check", "through the FMUs on the tuning draws"), ("fresh", "on fresh draws (batch engine)"),
                      ("fresh_fmu", "through the FMUs on fresh draws")):
        c = s.get(key)
        if c:
            print(f"  check {what}: funnel and criteria held on {c['held']} of {c['draws']} (worst max |e1|/edge "
                  f"{c['worst_max_bound_ratio']:.3f})")
    if s.get("wall_s") is not None:
        print(f"  the whole command: {s['wall_s']:.1f} s (the search {s['search_s']:.1f} s, the rest its checks and "
              f"files; the budget's seconds bound the search)")
    print(f"written to {out}/: tuned.toml, designs.csv, best.csv, convergence.png, tune.json, journal.jsonl, "
          "check.toml, fresh.toml, fresh-fmu.toml"
          + (", check/, fresh/, fresh-fmu/" if s.get("check") else ""))
