"""``pptc inspect``: an FMU's variables, as a table or as JSON."""

from __future__ import annotations

from .common import RAW

__all__ = ["register", "command"]

CAUSALITIES = ("parameter", "input", "output", "local", "calculatedParameter", "independent")


def register(sub) -> None:
    i = sub.add_parser("inspect", help="list an FMU's variables: causality, type, start, unit, description",
                       description="List every variable of an FMI 2.0 or 3.0 FMU with its causality, variability, "
                                   "type, start value, unit and description. FMU is a .fmu file, a built-in FMU name "
                                   "(built if needed) or a plant description file (.toml, built if needed).",
                       epilog="examples:\n  pptc inspect PptcControllerN4\n"
                              "  pptc inspect fmus/PptcPlantExample1.fmu --causality parameter\n"
                              "  pptc inspect scenarios/plants/example4.toml --json",
                       formatter_class=RAW)
    i.add_argument("fmu", metavar="FMU", help=".fmu file, built-in FMU name or plant description (.toml)")
    i.add_argument("--json", action="store_true", help="print JSON instead of a table")
    i.add_argument("--causality", choices=CAUSALITIES, help="list only variables of this causality")
    i.set_defaults(func=command)


def command(args) -> int:
    from .inspection import describe_fmu, format_table

    info = describe_fmu(args.fmu, log=(lambda *_: None))
    if args.json:
        import json

        if args.causality:
            info["variables"] = [v for v in info["variables"] if v["causality"] == args.causality]
        print(json.dumps(info, indent=1))
    else:
        print(format_table(info, causality=args.causality))
    return 0
