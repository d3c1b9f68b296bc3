"""``pptc report FOLDER``: write ``report.html`` for a run, study or tune folder; and the one call
``pptc run``, ``pptc sweep`` and ``pptc tune`` make to write theirs (:func:`after`)."""

from __future__ import annotations

import sys

from .common import RAW

__all__ = ["register", "command", "after", "add_option"]


def register(sub) -> None:
    r = sub.add_parser("report", help="write report.html for a run, study or tune folder",
                       description="Write report.html into a run folder (summary.json, results.csv), a study folder "
                                   "(points.csv, max_step.json) or a tune folder (tune.json): one self-contained "
                                   "page with interactive plots, to open offline in a browser. Also for a folder "
                                   "written before reports existed (it reads only the files the folder has). Exit "
                                   "codes: 0 written, 2 not such a folder, or the report cannot be written.",
                       epilog="examples:\n  pptc report runs/example1\n  pptc report runs/robustness-example1\n"
                              "  pptc report runs/tune-example4",
                       formatter_class=RAW)
    r.add_argument("folder", metavar="FOLDER", help="a run, study or tune folder")
    r.add_argument("--quiet", action="store_true", help="print nothing")
    r.set_defaults(func=command)


def add_option(parser) -> None:
    """``--no-report`` on a command that writes one by default."""
    parser.add_argument("--no-report", action="store_true", help="skip report.html (pptc report FOLDER writes it later)")


def command(args) -> int:
    from ..report import write_report

    path = write_report(args.folder)
    if not args.quiet:
        print(f"written: {path}")
    return 0


def after(args, folder, name: str, status: str | None = None) -> None:
    """The report of the folder a command wrote, unless ``--no-report``: its path on stdout when
    that is a terminal (not with ``--quiet``: the lines a script reads stay as they were), or one
    line on stderr when it cannot be written; the command's result stands. A run that was
    interrupted (the user wants it to stop) or could not write its results gets none."""
    if getattr(args, "no_report", False) or folder is None or status in ("interrupted", "write_failed"):
        return
    from ..report import try_write_report

    path, problem = try_write_report(folder)
    if problem is not None:
        print(f"pptc {name}: report not written: {problem}", file=sys.stderr)
    elif not getattr(args, "quiet", False) and sys.stdout.isatty():
        print(f"report: {path}")
