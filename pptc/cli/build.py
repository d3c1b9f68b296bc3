"""``pptc build``: the FMUs, built only where their sources changed."""

from __future__ import annotations

from pathlib import Path

from ..errors import EXIT_ENVIRONMENT, EXIT_OK, EXIT_USAGE, InputError
from .common import RAW, log_for

__all__ = ["register", "command"]


def register(sub) -> None:
    b = sub.add_parser("build", help="build the plant and controller FMUs",
                       description="Build FMUs with pythonfmu: without options the paper's plants "
                                   "(PptcPlantExample1, PptcPlantExample2) and controllers (PptcControllerN3, "
                                   "PptcControllerN2) and the reference signals (PptcReference); controllers of any "
                                   "order 2..8; plant FMUs from plant description files; reference FMUs from a "
                                   "table. Unchanged FMUs are not rebuilt. Without --out they go to the FMU "
                                   "folder: $PPTC_FMU_DIR, the checkout's fmus/, or the per-user cache folder. "
                                   f"Exit codes: {EXIT_OK} built or up to date, {EXIT_USAGE} bad input (a description, "
                                   f"a table, a name, the folder), {EXIT_ENVIRONMENT} environment not supported (not "
                                   f"Linux x86-64, or a pythonfmu binary pptc does not know: the line names the "
                                   f"command that fixes it).",
                       epilog="examples:\n  pptc build\n  pptc build --out build/fmus --force\n"
                              "  pptc build --controller-order 4\n"
                              "  pptc build --plant scenarios/plants/example4.toml --out build/fmus\n"
                              "  pptc build --controller-for scenarios/plants/motor_link.toml\n"
                              "  pptc build --only PptcPlantExample1\n"
                              "  pptc build --reference-table profile.csv --name MyProfile --out build/fmus",
                       formatter_class=RAW)
    b.add_argument("--out", metavar="DIR", help="output folder (default: the FMU folder, see above)")
    b.add_argument("--force", action="store_true", help="rebuild even if the sources did not change")
    b.add_argument("--only", metavar="NAME", action="append", help="build only this built-in FMU (repeatable)")
    b.add_argument("--controller-order", metavar="N", type=int, action="append",
                   help="build the controller FMU PptcControllerN<N> of order N = 2..8 (repeatable)")
    b.add_argument("--plant", metavar="FILE.toml", action="append",
                   help="build the plant FMU of a plant description file (repeatable; <name>.fmu)")
    b.add_argument("--controller-for", metavar="FILE.toml", action="append",
                   help="build the controller FMU for a plant description (repeatable; PptcControllerFor<name>.fmu): "
                        "its known input gains, actuator limits and units as the controller's defaults")
    b.add_argument("--all", action="store_true", help="build every built-in FMU (all controller orders)")
    b.add_argument("--fmi", type=int, default=2, choices=(2, 3),
                   help="FMI version (default 2); 3 builds the FMI 3.0 versions (pythonfmu3) into the fmi3/ "
                        "subfolder of the FMU folder (into DIR itself with --out DIR)")
    b.add_argument("--reference-table", metavar="FILE.csv",
                   help="build a reference FMU from a CSV of time,value (with --name; linear, held at the ends)")
    b.add_argument("--name", metavar="NAME", help="with --reference-table: the FMU's name (DIR/NAME.fmu)")
    b.add_argument("--quiet", action="store_true", help="print nothing")
    b.set_defaults(func=command)


def _out(args) -> Path | None:
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a directory")
    return out


def _names(args) -> list[str]:
    from ..fmubuild import BUILTIN_NAMES, CONTROLLER_ORDERS
    from ..names import hint

    names = list(args.only or [])
    for name in names:
        if name not in BUILTIN_NAMES:
            raise InputError(f"--only {name}: no such FMU{hint(name, BUILTIN_NAMES)}; built-in FMUs: "
                             f"{', '.join(BUILTIN_NAMES)}")
    for order in args.controller_order or []:
        if order not in CONTROLLER_ORDERS:
            raise InputError(f"--controller-order {order}: must be in {CONTROLLER_ORDERS.start}.."
                             f"{CONTROLLER_ORDERS.stop - 1}")
        names.append(f"PptcControllerN{order}")
    return list(BUILTIN_NAMES) if args.all else names


def command(args) -> int:
    from ..fmubuild import build_all, build_description

    if args.reference_table is not None or args.name is not None:
        return _reference_table(args)
    names, out, log = _names(args), _out(args), log_for(args)
    from ..fmubuild.controller_for import build_controller_for

    plants, controllers = list(args.plant or []), list(args.controller_for or [])
    if names or not (plants or controllers):
        build_all(out, force=args.force, names=names or None, log=log, fmi=args.fmi)
    for description in plants:
        build_description(description, out, force=args.force, log=log, fmi=args.fmi)
    for description in controllers:
        build_controller_for(description, out, force=args.force, log=log, fmi=args.fmi)
    return 0


def _reference_table(args) -> int:
    """``pptc build --reference-table FILE.csv --name NAME [--out DIR] [--force]``."""
    from ..fmubuild import build_reference_table

    if args.reference_table is None or args.name is None:
        raise InputError("--reference-table FILE.csv and --name NAME go together")
    if args.only:
        raise InputError("--reference-table builds one FMU of its own; drop --only")
    path, rebuilt = build_reference_table(args.reference_table, args.name, _out(args), force=args.force, fmi=args.fmi,
                                          log=log_for(args))
    if not args.quiet:
        print(f"{'built' if rebuilt else 'up to date'}: {path}")
    return 0
