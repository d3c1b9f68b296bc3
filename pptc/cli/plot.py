"""``pptc plot`` (a run's figures again) and ``pptc compare`` (several runs side by side)."""

from __future__ import annotations

from .common import RAW

__all__ = ["register", "plot", "compare"]


def register(sub) -> None:
    from ..figures import FIGURES, FORMATS

    p = sub.add_parser("plot", help="draw a run's figures again from its results.csv",
                       description="Draw the figures of a run folder again from its results.csv (the loops and "
                                   "units from its provenance.json), into the same folder.",
                       epilog="examples:\n  pptc plot runs/example1\n  pptc plot runs/example1 --only tracking "
                              "--only error_funnel --format svg\n\nfigures: " + ", ".join(FIGURES),
                       formatter_class=RAW)
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (results.csv, summary.json)")
    p.add_argument("--only", metavar="NAME", action="append",
                   help="draw only this figure (repeatable, or comma-separated), e.g. tracking")
    p.add_argument("--format", choices=FORMATS, default="png", help="file format (default png)")
    p.add_argument("--quiet", action="store_true", help="print nothing")
    p.set_defaults(func=plot)
    c = sub.add_parser("compare", help="overlay several runs and print their metrics side by side",
                       description="Overlay e1 in its band, v, and y against y_r of several runs (every analysis "
                                   "loop of each: a column per run and loop) in compare.<format>, print their "
                                   "metrics side by side, with every parameter whose value differs between them, "
                                   "and write the table as compare.csv. One run with several loops compares its "
                                   "loops.",
                       epilog="examples:\n  pptc run scenarios/example1.toml --out runs/h1e-3\n"
                              "  pptc run scenarios/example1.toml --step 5e-3 --out runs/h5e-3\n"
                              "  pptc compare runs/h1e-3 runs/h5e-3 --out runs/compare-h\n"
                              "  pptc run scenarios/example3.toml && pptc compare runs/example3   # MTN against RBF",
                       formatter_class=RAW)
    c.add_argument("run_dirs", metavar="RUN_DIR", nargs="+", help="run folders (two or more, or one with several analysis loops)")
    c.add_argument("--out", metavar="DIR", default="runs/compare",
                   help="where compare.csv and the figure go (default runs/compare)")
    c.add_argument("--format", choices=FORMATS, default="png", help="figure format (default png)")
    c.set_defaults(func=compare)


def plot(args) -> int:
    from ..figures.replot import replot

    only = [n.strip() for item in args.only or [] for n in item.split(",") if n.strip()] or None
    written = replot(args.run_dir, only=only, fmt=args.format)
    if not args.quiet:
        print(f"written to {args.run_dir}/: {', '.join(p.name for p in written) or 'no figure (none applies)'}")
    return 0


def compare(args) -> int:
    from ..figures.compare import compare as compare_runs, format_table

    rows, written = compare_runs(args.run_dirs, args.out, fmt=args.format)
    print(format_table(rows))
    print(f"written to {args.out}/: {', '.join(p.name for p in written)}")
    return 0
