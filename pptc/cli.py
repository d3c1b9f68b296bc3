"""The ``pptc`` command line.

Examples::

    pptc run scenarios/example1.toml          # build what is missing, co-simulate, write runs/example1/
    pptc run scenarios/example2.toml --step 0.01 --stop 100 --order jacobi
    pptc build                                # build all FMUs into the project's fmus/ folder
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .master.system import ORDERS

__all__ = ["main"]

from .summary import EXIT_USAGE  # noqa: E402 - one definition of the exit codes (pptc.summary)

DESCRIPTION = """Co-simulate the MTN prescribed-performance tracking controller and hysteretic plants as FMI 2.0
co-simulation FMUs.

examples:
  pptc run scenarios/example1.toml          # build what is missing, co-simulate, write runs/example1/
  pptc run scenarios/example2.toml --step 0.01 --stop 100 --order jacobi
  pptc plot runs/example1 --format svg      # the figures again, from results.csv
  pptc compare runs/example1 runs/example1-2
  pptc build                                # build all FMUs into the project's fmus/ folder
"""


class UserError(Exception):
    """A mistake of the user's: reported in one line, exit code 2, no traceback."""


def _cmd_build(args) -> int:
    from plant import DescriptionError

    from .build import CONTROLLER_ORDERS, DEFAULT_BUILD, FMI3_PREFIX, VARIANTS, Fmi3Description, build_all, \
        build_description

    if args.reference_table is not None or args.name is not None:
        return _build_reference_table(args)
    known = [v.name for v in VARIANTS]
    names = list(args.only or [])
    for name in names:
        if name not in known:
            raise UserError(f"--only {name}: no such FMU{_hint(name, known)}; built-in FMUs: {', '.join(known)}")
    for order in args.controller_order or []:
        if order not in CONTROLLER_ORDERS:
            raise UserError(f"--controller-order {order}: must be in {CONTROLLER_ORDERS.start}.."
                            f"{CONTROLLER_ORDERS.stop - 1}")
        names.append(f"PptcControllerN{order}")
    if args.all:
        names = known
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    log = (lambda *_: None) if args.quiet else print
    plants = list(args.plant or [])
    if args.fmi == 3:       # the FMI 3.0 versions: into the fmi3/ subfolder of the FMU folder
        names = [FMI3_PREFIX + n for n in names or DEFAULT_BUILD] if names or not plants else []
        plants = [Fmi3Description(p) for p in plants]
    try:
        if names or not plants:
            build_all(out, force=args.force, names=names or DEFAULT_BUILD, log=log)
        for description in plants:
            build_description(description, out, force=args.force, log=log)
    except DescriptionError as exc:
        raise UserError(str(exc)) from None
    except OSError as exc:
        where = exc.filename or out or "the FMU folder"
        raise UserError(f"cannot write the FMUs to {where}: {exc.strerror or exc}") from None
    return 0


def _hint(name, options):
    from .master.names import hint

    return hint(name, options)


def _cmd_inspect(args) -> int:
    from .inspection import InspectError, describe_fmu, format_table

    try:
        info = describe_fmu(args.fmu, log=(lambda *_: None))
    except InspectError as exc:
        raise UserError(str(exc)) from None
    if args.json:
        import json

        if args.causality:
            info["variables"] = [v for v in info["variables"] if v["causality"] == args.causality]
        print(json.dumps(info, indent=1))
    else:
        print(format_table(info, causality=args.causality))
    return 0


def _build_reference_table(args) -> int:
    """``pptc build --reference-table FILE.csv --name NAME [--out DIR] [--force]``."""
    from .build import build_reference_table

    if args.reference_table is None or args.name is None:
        raise UserError("--reference-table FILE.csv and --name NAME go together")
    if args.only:
        raise UserError("--reference-table builds one FMU of its own; drop --only")
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    if args.fmi == 3:       # into the fmi3/ subfolder of the FMU folder, as the built-in ones
        from .build import default_fmu_dir

        out = (out if out is not None else default_fmu_dir()) / "fmi3"
    try:
        path, rebuilt = build_reference_table(args.reference_table, args.name, out, force=args.force, fmi=args.fmi)
    except ValueError as exc:
        raise UserError(" ".join(str(exc).split())) from None
    if not args.quiet:
        print(f"{'built' if rebuilt else 'up to date'}: {path}")
    return 0


def _scenario_from_args(args):
    """The scenario file with the command line's overrides, validated after they are applied."""
    from .build import VARIANTS
    from .scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(args.scenario, [v.name for v in VARIANTS])
        scenario = scenario.with_overrides(step=args.step, stop=args.stop, order=args.order,
                                           decimation=getattr(args, "decimation", None))
        if getattr(args, "set", None):
            scenario = scenario.with_parameters(dict(_parse_set(s) for s in args.set))
    except ScenarioError as exc:
        raise UserError(str(exc)) from None
    return scenario


def _prepare(scenario, log):
    """Build what is missing and check the scenario against its FMUs; one line on a mistake."""
    from .master import ConfigurationError
    from .run import prepare_run

    try:
        return prepare_run(scenario, log)
    except ConfigurationError as exc:
        where = f"{exc.where}: " if exc.where else ""
        raise UserError(f"{scenario.source}: {where}{exc}") from None


def _cmd_run(args) -> int:
    from .run import OutputError, choose_out_dir, run_scenario, text_summary

    if args.time_limit is not None and not (args.time_limit > 0 and args.time_limit < float("inf")):
        raise UserError(f"--time-limit {args.time_limit}: must be a positive number of seconds")
    scenario = _scenario_from_args(args)
    prepared = _prepare(scenario, (lambda *_: None) if args.quiet else print)
    try:
        out_dir = choose_out_dir(scenario, args.out, args.force)
    except OutputError as exc:
        raise UserError(str(exc)) from None
    from .run import release

    try:
        outcome = run_scenario(scenario, out_dir, quiet=args.quiet, figures=not args.no_figures, prepared=prepared,
                               time_limit=args.time_limit)
    finally:
        release(out_dir)
    if outcome.status == "write_failed":
        s = outcome.summary
        print(f"pptc run {scenario.name}: write_failed: {s.get('write_error') or s['message']}", file=sys.stderr)
    elif outcome.summary.get("failed_at_initialization"):
        s = outcome.summary
        print(f"pptc run: error: {scenario.source}: instances.{s['failed_instance']}: "
              f"{' '.join(s['message'].split())} (summary in {out_dir}/summary.json)", file=sys.stderr)
    elif not args.quiet:
        print(text_summary(outcome))
    elif outcome.status != "ok":
        print(f"pptc run {scenario.name}: {outcome.status}: {outcome.summary['message']}", file=sys.stderr)
    return outcome.exit_code


def _cmd_sweep(args) -> int:
    from .build import VARIANTS
    from .master import ConfigurationError
    from .scenario import ScenarioError
    from .study import load_study
    from .sweep import find_max_step, run_study

    builtin = [v.name for v in VARIANTS]
    try:
        study = load_study(args.study, builtin)
    except ScenarioError as exc:
        raise UserError(str(exc)) from None
    if args.workers is not None and not 1 <= args.workers <= 1024:
        raise UserError(f"--workers {args.workers}: must be in 1..1024")
    if args.time_limit is not None:
        if not (args.time_limit > 0 and args.time_limit < float("inf")):
            raise UserError(f"--time-limit {args.time_limit}: must be a positive number of seconds")
        from dataclasses import replace

        study = replace(study, time_limit=args.time_limit)
    if args.scheduler:
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            raise UserError("--scheduler needs dask.distributed: pip install -e \".[dask]\"") from None
    out = Path(args.out) if args.out else Path("runs") / study.name
    import signal

    def _term(signum, frame):
        raise KeyboardInterrupt
    if __import__("threading").current_thread() is __import__("threading").main_thread():
        signal.signal(signal.SIGTERM, _term)
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / ".pptc-write-test").write_text("")
        (out / ".pptc-write-test").unlink()
    except OSError as exc:
        raise UserError(f"cannot write to the study folder {out}: {exc.strerror or exc}") from None
    try:
        if args.find_max_step:
            ms = study.max_step
            if not args.quiet:
                print(f"pptc sweep {study.name}: scan of the communication step from {ms['low']:g} to "
                      f"{ms['high']:g} s (grid ratio {ms['ratio']:g}, then refined to {ms['resolution']:.3g})")
            result = find_max_step(study, out, quiet=args.quiet, workers=args.workers, scheduler=args.scheduler)
            if not args.quiet:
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
            return 0
        rows = run_study(study, out, workers=args.workers, scheduler=args.scheduler, quiet=args.quiet,
                         builtin_fmus=builtin, figures=not args.no_figures)
    except (ConfigurationError, ValueError) as exc:
        if str(exc).startswith("--"):
            raise UserError(str(exc)) from None
        raise UserError(f"{study.source}: {exc}") from None
    except KeyboardInterrupt:
        print(f"pptc sweep {study.name}: interrupted; the points done are kept in {out}/points, "
              f"run the same command again to go on", file=sys.stderr)
        return 130
    if not args.quiet:
        held = sum(1 for r in rows if r["funnel_held"])
        failed = sum(1 for r in rows if r["status"] in ("error", "timed_out", "write_failed"))
        print(f"pptc sweep {study.name}: {len(rows)} points, funnel held in {held}, violated in "
              f"{len(rows) - held - failed}, failed {failed}")
        print(f"written to {out}/: points.csv, figures, points/<id>/summary.json")
    return 0


def _load_for_export(args):
    """Scenario + overrides, validated against the FMUs (built if needed): (scenario, FMU paths)."""
    scenario = _scenario_from_args(args)
    prepared = _prepare(scenario, lambda *_: None)
    target = Path(args.output)
    if target.is_dir():
        raise UserError(f"-o {target}: is a directory; name the file to write")
    if not target.parent.is_dir():
        raise UserError(f"-o {target}: the folder {target.parent} does not exist")
    return scenario, prepared.paths, target


def _cmd_export_ssp(args) -> int:
    from .ssp import export_ssp

    scenario, paths, target = _load_for_export(args)
    if target.suffix != ".ssp":
        raise UserError(f"-o {target}: an SSP archive must end in .ssp")
    export_ssp(scenario, paths, target)
    print(f"written {target}: {len(scenario.instances)} components, {len(scenario.connections)} connections, "
          f"step {scenario.step:g} s, 0..{scenario.stop:g} s")
    return 0


def _cmd_export_container(args) -> int:
    from .container import export_container

    scenario, paths, target = _load_for_export(args)
    if target.suffix != ".fmu":
        raise UserError(f"-o {target}: an FMU must end in .fmu")
    export_container(scenario, paths, target)
    print(f"written {target}: {len(scenario.instances)} FMUs in one container, internal step {scenario.step:g} s")
    return 0


def _cmd_plot(args) -> int:
    from .plot import PlotError, replot

    only = [n.strip() for item in args.only or [] for n in item.split(",") if n.strip()] or None
    try:
        written = replot(args.run_dir, only=only, fmt=args.format)
    except PlotError as exc:
        raise UserError(str(exc)) from None
    if not args.quiet:
        print(f"written to {args.run_dir}/: {', '.join(p.name for p in written) or 'no figure (none applies)'}")
    return 0


def _cmd_compare(args) -> int:
    from .plot import PlotError, compare, format_table

    try:
        rows, written = compare(args.run_dirs, args.out, fmt=args.format)
    except PlotError as exc:
        raise UserError(str(exc)) from None
    print(format_table(rows))
    print(f"written to {args.out}/: {', '.join(p.name for p in written)}")
    return 0


def _version_text() -> str:
    from .provenance import versions

    v = versions()
    return (f"pptc {v['pptc']} (Python {v['python']}, fmpy {v['fmpy']}, pythonfmu {v['pythonfmu']}, "
            f"numpy {v['numpy']})")


class _VersionAction(argparse.Action):
    """``--version``: the versions are looked up only when asked for (``importlib.metadata`` scans
    every installed distribution, which every other command can do without)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0,
                         help=help or "show the versions of pptc and its main libraries and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        parser._print_message(_version_text() + "\n", sys.stdout)
        parser.exit()


def _parse_set(text: str):
    """``instance.parameter=value`` -> (name, value): int, float or true/false."""
    name, sep, raw = text.partition("=")
    if not sep or not name.strip():
        raise UserError(f"--set {text}: expected instance.parameter=value")
    raw = raw.strip()
    if raw.lower() in ("true", "false"):
        return name.strip(), raw.lower() == "true"
    try:
        return name.strip(), int(raw)
    except ValueError:
        try:
            return name.strip(), float(raw)
        except ValueError:
            raise UserError(f"--set {text}: {raw!r} is not a number or true/false") from None


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pptc", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    parser.subcommands = sub.choices
    r = sub.add_parser("run", help="co-simulate a scenario: results.csv, summary.json, figures",
                       description="Co-simulate a scenario with the fmpy master. Builds missing built-in FMUs, "
                                   "writes results.csv (as the run goes), summary.json and PNG figures into the "
                                   "run folder. Exit codes: 0 ok, 2 bad input, 3 bound violated, 4 FMU failure, "
                                   "130 interrupted.",
                       epilog="examples:\n  pptc run scenarios/example1.toml\n"
                              "  pptc run scenarios/example2.toml --step 0.01 --stop 100\n"
                              "  pptc run scenarios/example1.toml --order jacobi --out runs/ex1-jacobi --force",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("scenario", metavar="SCENARIO", help="scenario file (TOML)")
    r.add_argument("--out", metavar="DIR", help="run folder (default runs/<scenario name>/, or a new "
                                                "runs/<name>-N/ if that one holds a run)")
    r.add_argument("--force", action="store_true", help="replace the results in an existing --out folder")
    r.add_argument("--step", type=float, metavar="H", help="communication step in s (overrides the scenario)")
    r.add_argument("--stop", type=float, metavar="T", help="stop time in s (overrides the scenario)")
    r.add_argument("--order", choices=ORDERS, help="master algorithm (overrides the scenario)")
    r.add_argument("--set", metavar="INST.PARAM=VALUE", action="append",
                   help="set a parameter (repeatable), e.g. --set plant.iota=2.5")
    r.add_argument("--decimation", type=int, metavar="N", help="record every N-th point (overrides the scenario)")
    r.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    r.add_argument("--time-limit", type=float, metavar="SECONDS",
                   help="end the run after this much wall time (status timed_out, exit code 6; rows kept)")
    r.set_defaults(func=_cmd_run)
    w = sub.add_parser("sweep", help="run a study: many independent co-simulations",
                       description="Run the points of a study (a base scenario and the parameters to vary) as "
                                   "independent co-simulations, each in its own process, locally or on a Dask "
                                   "cluster. Points already done are skipped.",
                       epilog="examples:\n  pptc sweep scenarios/study-robustness-example1.toml --workers 2\n"
                              "  pptc sweep scenarios/study-robustness-example2.toml --find-max-step\n"
                              "  pptc sweep STUDY.toml --scheduler tcp://10.0.0.5:8786",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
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
    w.set_defaults(func=_cmd_sweep)
    for name, func, what, ext in (("export-ssp", "_cmd_export_ssp", "an SSP 1.0 archive (SystemStructure.ssd + "
                                                                   "resources/*.fmu) for libcosim, Ecos, fmpy ...",
                                   ".ssp"),
                                  ("export-container", "_cmd_export_container", "one FMU (fmpy's container FMU) "
                                   "holding the closed loop", ".fmu")):
        e = sub.add_parser(name, help=f"write the scenario as {what.split(' (')[0]}",
                           description=f"Write the scenario as {what}",
                           epilog=f"example:\n  pptc {name} scenarios/example1.toml -o example1{ext}",
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        e.add_argument("scenario", metavar="SCENARIO", help="scenario file (TOML)")
        e.add_argument("-o", "--output", required=True, metavar=f"FILE{ext}", help="the file to write")
        e.add_argument("--step", type=float, metavar="H", help="communication step (overrides the scenario)")
        e.add_argument("--stop", type=float, metavar="T", help="stop time (overrides the scenario)")
        e.add_argument("--order", choices=ORDERS, help="recorded in the annotation")
        e.set_defaults(func=globals()[func])
    b = sub.add_parser("build", help="build the plant and controller FMUs",
                       description="Build FMUs with pythonfmu: without options the paper's plants "
                                   "(PptcPlantExample1, PptcPlantExample2) and controllers (PptcControllerN3, "
                                   "PptcControllerN2) and the reference signals (PptcReference); controllers of any "
                                   "order 2..8; plant FMUs from plant description files; reference FMUs from a "
                                   "table. Unchanged FMUs are not rebuilt.",
                       epilog="examples:\n  pptc build\n  pptc build --out build/fmus --force\n"
                              "  pptc build --controller-order 4\n"
                              "  pptc build --plant scenarios/plants/example4.toml --out build/fmus\n"
                              "  pptc build --only PptcPlantExample1\n"
                              "  pptc build --reference-table profile.csv --name MyProfile --out build/fmus",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    b.add_argument("--out", metavar="DIR", help="output folder (default: the project's fmus/ folder)")
    b.add_argument("--force", action="store_true", help="rebuild even if the sources did not change")
    b.add_argument("--only", metavar="NAME", action="append", help="build only this built-in FMU (repeatable)")
    b.add_argument("--controller-order", metavar="N", type=int, action="append",
                   help="build the controller FMU PptcControllerN<N> of order N = 2..8 (repeatable)")
    b.add_argument("--plant", metavar="FILE.toml", action="append",
                   help="build the plant FMU of a plant description file (repeatable; <name>.fmu)")
    b.add_argument("--all", action="store_true", help="build every built-in FMU (all controller orders)")
    b.add_argument("--fmi", type=int, default=2, choices=(2, 3), help="FMI version (default 2); 3 builds the FMI 3.0 versions (pythonfmu3) into the fmi3/ "
                        "subfolder of the FMU folder (DIR/fmi3 with --out DIR)")
    b.add_argument("--reference-table", metavar="FILE.csv",
                   help="build a reference FMU from a CSV of time,value (with --name; linear, held at the ends)")
    b.add_argument("--name", metavar="NAME", help="with --reference-table: the FMU's name (DIR/NAME.fmu)")
    b.add_argument("--quiet", action="store_true", help="print nothing")
    b.set_defaults(func=_cmd_build)
    i = sub.add_parser("inspect", help="list an FMU's variables: causality, type, start, unit, description",
                       description="List every variable of an FMI 2.0 FMU with its causality, variability, type, "
                                   "start value, unit and description. FMU is a .fmu file, a built-in FMU name "
                                   "(built if needed) or a plant description file (.toml, built if needed).",
                       epilog="examples:\n  pptc inspect PptcControllerN4\n"
                              "  pptc inspect fmus/PptcPlantExample1.fmu --causality parameter\n"
                              "  pptc inspect scenarios/plants/example4.toml --json",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    i.add_argument("fmu", metavar="FMU", help=".fmu file, built-in FMU name or plant description (.toml)")
    i.add_argument("--json", action="store_true", help="print JSON instead of a table")
    i.add_argument("--causality", choices=("parameter", "input", "output", "local", "calculatedParameter",
                                           "independent"), help="list only variables of this causality")
    i.set_defaults(func=_cmd_inspect)
    from .figures import FIGURES, FORMATS

    p = sub.add_parser("plot", help="draw a run's figures again from its results.csv",
                       description="Draw the figures of a run folder again from its results.csv (the loops and "
                                   "units from its provenance.json), into the same folder.",
                       epilog="examples:\n  pptc plot runs/example1\n  pptc plot runs/example1 --only tracking "
                              "--only error_funnel --format svg\n\nfigures: " + ", ".join(FIGURES),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (results.csv, summary.json)")
    p.add_argument("--only", metavar="NAME", action="append",
                   help="draw only this figure (repeatable, or comma-separated), e.g. tracking")
    p.add_argument("--format", choices=FORMATS, default="png", help="file format (default png)")
    p.add_argument("--quiet", action="store_true", help="print nothing")
    p.set_defaults(func=_cmd_plot)
    c = sub.add_parser("compare", help="overlay several runs and print their metrics side by side",
                       description="Overlay e1 in its band, v, and y against y_r of several runs (the first loop "
                                   "of each) in compare.<format>, print their metrics side by side, with every "
                                   "parameter whose value differs between them, and write the table as compare.csv.",
                       epilog="example:\n  pptc run scenarios/example1.toml --out runs/h1e-3\n"
                              "  pptc run scenarios/example1.toml --step 5e-3 --out runs/h5e-3\n"
                              "  pptc compare runs/h1e-3 runs/h5e-3 --out runs/compare-h",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    c.add_argument("run_dirs", metavar="RUN_DIR", nargs="+", help="run folders (two or more)")
    c.add_argument("--out", metavar="DIR", default="runs/compare",
                   help="where compare.csv and the figure go (default runs/compare)")
    c.add_argument("--format", choices=FORMATS, default="png", help="figure format (default png)")
    c.set_defaults(func=_cmd_compare)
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
    """Entry point; returns the exit code (0 ok, 2 usage or input error)."""
    from . import provenance

    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    parser = make_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:       # the subcommand's usage, not the top-level one (argparse would print that)
        parser.subcommands[args.command].error(_unrecognized(argv, extra))
    provenance.set_command(["pptc", *argv])
    try:
        return args.func(args)
    except UserError as exc:
        print(f"pptc {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:      # the environment: PPTC_FMU_DIR or an --out folder that cannot be written ...
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"pptc {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    finally:
        provenance.set_command(None)


class _SafeStream:
    """stdout/stderr that never raise: a closed pipe (``pptc run ... | head -1``) or a full
    device loses the text, not the exit code."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        try:
            return self._stream.write(text)
        except (OSError, ValueError):
            return len(text)

    def flush(self):
        try:
            self._stream.flush()
        except (OSError, ValueError):
            pass

    def __getattr__(self, name):
        return getattr(self._stream, name)


def entry() -> None:
    """Console entry point (``pptc``, ``python -m pptc.cli``): :func:`main`, then exit at once.

    pythonfmu 0.7.0's binary tears its interpreter state down from a shared-library destructor
    when the process exits; run after Python's own finalization, that can corrupt the heap
    (glibc: "corrupted double-linked list", SIGABRT), seen for about one ``pptc run`` in ten
    under a loaded parallel sweep, always after every result had been written. Everything is
    closed and flushed here (the extracted FMUs' folders removed: ``atexit`` does not run), then
    ``os._exit`` skips those destructors.
    """
    import os

    from .master.archive import finish_removals

    for name in ("stdout", "stderr"):
        if getattr(sys, name) is not None:
            setattr(sys, name, _SafeStream(getattr(sys, name)))
    try:
        code = main()
    except KeyboardInterrupt:       # Ctrl-C outside a run (a run handles it itself: exit 130 with a summary)
        print("pptc: interrupted", file=sys.stderr)
        code = 130
    finish_removals()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    entry()
