"""The ``pptc`` command line: the parser and :func:`main`.

Every command is a module of this package with a ``register(subparsers)``; :func:`main` runs one
in this process and returns its exit code, mapping errors to exit codes in one place
(:attr:`pptc.errors.PptcError.exit_code`). What belongs to the process - signal handlers,
streams that never raise, the exit itself - is the console script's (:func:`pptc.cli.process.command`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping

from ..errors import EXIT_USAGE, PptcError
from . import build, design, export, inspect, plot, report, run, sweep, tune

__all__ = ["main", "make_parser"]

COMMANDS = (run, sweep, tune, design, report, build, inspect, plot, export)
"""The command modules, in the order of the help text."""

DESCRIPTION = """Co-simulate the MTN prescribed-performance tracking controller and hysteretic plants as FMI 2.0
and 3.0 co-simulation FMUs.

examples:
  pptc run scenarios/example1.toml          # build what is missing, co-simulate, write runs/example1/
  pptc run scenarios/example2.toml --step 0.01 --stop 100 --order jacobi
  pptc plot runs/example1 --format svg      # the figures again, from results.csv
  pptc report runs/example1                 # report.html: the run in a browser, offline
  pptc compare runs/example1 runs/example1-2
  pptc sweep scenarios/study-montecarlo-example2.toml   # 10,000 points at once (the batch engine)
  pptc tune scenarios/tune-example4.toml    # find gains that hold on every draw of the hysteresis
  pptc design my_plant.toml --out my.toml   # a starting design for a plant of your own
  pptc build                                # build the paper's FMUs into the FMU folder
"""


def _version_text() -> str:
    from ..results.provenance import versions

    v = versions()
    return (f"pptc {v['pptc']} (Python {v['python']}, fmpy {v['fmpy']}, pythonfmu {v['pythonfmu']}, "
            f"numpy {v['numpy']})")


class _VersionAction(argparse.Action):
    """``--version``: the versions are looked up only when asked for."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0,
                         help=help or "show the versions of pptc and its main libraries and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        print(_version_text())
        parser.exit()


class _Parser(argparse.ArgumentParser):
    """The top-level parser; ``subcommands``: each command's own parser, by name (for its usage)."""

    subcommands: Mapping[str, argparse.ArgumentParser]


def make_parser() -> _Parser:
    parser = _Parser(prog="pptc", description=DESCRIPTION,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in COMMANDS:
        module.register(sub)
    parser.subcommands = sub.choices
    return parser


def _unrecognized(argv, extra) -> str:
    """The message for arguments the subcommand does not take, with a hint for ``--set NAME VALUE``."""
    message = f"unrecognized arguments: {' '.join(extra)}"
    for k, token in enumerate(argv[:-2]):
        if token == "--set" and "=" not in argv[k + 1] and argv[k + 2] in extra:
            message += f" (--set takes INST.PARAM=VALUE as one word: --set {argv[k + 1]}={argv[k + 2]})"
            break
    return message


def main(argv=None) -> int:
    """Run one command in this process; returns its exit code (2 for bad input, in one line on stderr).

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``pptc`` (default ``sys.argv[1:]``).
    """
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    parser = make_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:       # the subcommand's usage, not the top-level one (argparse would print that)
        parser.subcommands[args.command].error(_unrecognized(argv, extra))
    args.argv = argv
    try:
        return args.func(args)
    except PptcError as exc:
        print(f"pptc {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except OSError as exc:      # the environment: a folder that cannot be read or written ...
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"pptc {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
