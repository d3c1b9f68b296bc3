"""``pptc run``: co-simulate a scenario into a run folder."""

from __future__ import annotations

import sys

from ..errors import exit_codes_help
from . import report
from .common import RAW, add_experiment_options, log_for, positive_seconds, scenario_from_args

__all__ = ["register", "command"]


def register(sub) -> None:
    r = sub.add_parser("run", help="co-simulate a scenario: results.csv, summary.json, figures",
                       description="Co-simulate a scenario with the fmpy master. Builds missing built-in FMUs, "
                                   "writes results.csv (as the run goes), summary.json and PNG figures into the "
                                   "run folder. " + exit_codes_help(),
                       epilog="examples:\n  pptc run scenarios/example1.toml\n"
                              "  pptc run scenarios/example2.toml --step 0.01 --stop 100\n"
                              "  pptc run scenarios/example1.toml --order jacobi --out runs/ex1-jacobi --force",
                       formatter_class=RAW)
    add_experiment_options(r)
    r.add_argument("--out", metavar="DIR", help="run folder (default runs/<scenario name>/, or a new "
                                                "runs/<name>-N/ if that one holds a run)")
    r.add_argument("--force", action="store_true", help="replace the results in an existing --out folder")
    r.add_argument("--set", metavar="INST.PARAM=VALUE", action="append",
                   help="set a parameter (repeatable), e.g. --set plant.iota=2.5")
    r.add_argument("--decimation", type=int, metavar="N", help="record every N-th point (overrides the scenario)")
    r.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    report.add_option(r)
    r.add_argument("--time-limit", type=float, metavar="SECONDS",
                   help="end the run after this much wall time (status timed_out, exit code 6; rows kept)")
    r.set_defaults(func=command)


def _refused_where(scenario, s: dict) -> str:
    """Who is at fault when an instance refused its initialization: the ``--set`` option of a
    parameter the FMU's message names, else the scenario file's instance."""
    import re

    prefix = f"instances.{s['failed_instance']}.parameters."
    for key, origin in scenario.set_from.items():
        if key.startswith(prefix) and re.search(rf"\b{re.escape(key[len(prefix):])}\b", s["message"]):
            return f"{origin} (instances.{s['failed_instance']})"
    return f"{scenario.source}: instances.{s['failed_instance']}"


def _warn(line: str) -> None:
    """A warning of the prepared run (an input left unconnected), on stderr before the run starts."""
    print(f"pptc run: warning: {line}", file=sys.stderr)


def command(args) -> int:
    from ..results.summary import text_summary
    from ..runner import run_in_folder

    positive_seconds(args.time_limit, "--time-limit")
    scenario = scenario_from_args(args)
    outcome = run_in_folder(scenario, args.out, args.force, log=log_for(args), warn=_warn, quiet=args.quiet,
                            figures=not args.no_figures, time_limit=args.time_limit, command=["pptc", *args.argv],
                            watch=True)
    out_dir = outcome.out_dir
    s = outcome.summary
    if outcome.status == "write_failed":
        print(f"pptc run {scenario.name}: write_failed: {s.get('write_error') or s['message']}", file=sys.stderr)
    elif s.get("failed_at_initialization"):
        print(f"pptc run: error: {_refused_where(scenario, s)}: {' '.join(s['message'].split())} (summary in "
              f"{out_dir}/summary.json)", file=sys.stderr)
    elif not args.quiet:
        print(text_summary(s, out_dir))
    elif outcome.status != "ok":
        print(f"pptc run {scenario.name}: {outcome.status}: {s['message']}", file=sys.stderr)
    report.after(args, out_dir, "run", outcome.status)
    return outcome.exit_code
