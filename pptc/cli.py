"""The ``pptc`` command line.

Examples::

    pptc build                 # build all FMUs into the project's fmus/ folder
    pptc build --out /tmp/fmus --force
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["main"]

EXIT_USAGE = 2


class UserError(Exception):
    """A mistake of the user's: reported in one line, exit code 2, no traceback."""


def _cmd_build(args) -> int:
    from .build import VARIANTS, build_all

    if args.fmi != 2:
        raise UserError(f"--fmi {args.fmi}: only FMI 2.0 FMUs are built (see the README on FMI 3.0)")
    names = args.only or None
    if names:
        known = {v.name for v in VARIANTS}
        for name in names:
            if name not in known:
                raise UserError(f"--only {name}: no such FMU; built-in FMUs: {', '.join(sorted(known))}")
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    build_all(out, force=args.force, names=names, log=(lambda *_: None) if args.quiet else print)
    return 0


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pptc", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    b = sub.add_parser("build", help="build the plant and controller FMUs",
                       description="Build the plant FMUs (one per plant model) and the controller FMUs (one per "
                                   "order) with pythonfmu. Unchanged FMUs are not rebuilt.",
                       epilog="examples:\n  pptc build\n  pptc build --out build/fmus --force\n"
                              "  pptc build --only PptcPlantExample1",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    b.add_argument("--out", metavar="DIR", help="output folder (default: the project's fmus/ folder)")
    b.add_argument("--force", action="store_true", help="rebuild even if the sources did not change")
    b.add_argument("--only", metavar="NAME", action="append", help="build only this FMU (repeatable)")
    b.add_argument("--fmi", type=int, default=2, choices=(2, 3), help="FMI version (default 2)")
    b.add_argument("--quiet", action="store_true", help="print nothing")
    b.set_defaults(func=_cmd_build)
    return parser


def main(argv=None) -> int:
    """Entry point; returns the exit code (0 ok, 2 usage or input error)."""
    parser = make_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except UserError as exc:
        print(f"pptc {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
