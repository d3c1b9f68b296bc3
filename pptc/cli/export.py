"""``pptc export-ssp`` and ``pptc export-container``: the scenario for other FMI tools."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import InputError
from .common import RAW, add_experiment_options, scenario_from_args

__all__ = ["register", "export_ssp", "export_container"]

_COMMANDS = (("export-ssp", "an SSP 1.0 archive (SystemStructure.ssd + resources/*.fmu) for libcosim, Ecos, fmpy ...",
              ".ssp", "the SSD's parameter sets"),
             ("export-container", "one FMU (fmpy's container FMU) holding the closed loop", ".fmu",
              "the container's parameters"))

_DEFAULTS_HELP = ("what the FMUs inside start with: 'scenario' (default) builds, for each instance the scenario "
                  "gives parameters, a variant of its FMU (<name>_<8 hex digits>) whose own defaults are those values, "
                  "so that a host that applies no parameter values still runs the scenario; 'generic' ships the FMUs "
                  "as built, the values only in {where}")


def register(sub) -> None:
    for name, what, ext, where in _COMMANDS:
        e = sub.add_parser(name, help=f"write the scenario as {what.split(' (')[0]}",
                           description=f"Write the scenario as {what}",
                           epilog=f"examples:\n  pptc {name} scenarios/example1.toml -o example1{ext}\n"
                                  f"  pptc {name} scenarios/example1.toml -o example1{ext} --defaults generic",
                           formatter_class=RAW)
        add_experiment_options(e, order_help="recorded in the annotation")
        e.add_argument("-o", "--output", required=True, metavar=f"FILE{ext}", help="the file to write")
        e.add_argument("--set", metavar="INST.PARAM=VALUE", action="append",
                       help="set a parameter (repeatable), as pptc run does: in the archive's parameter values")
        e.add_argument("--defaults", choices=("scenario", "generic"), default="scenario",
                       help=_DEFAULTS_HELP.format(where=where))
        e.set_defaults(func=export_ssp if ext == ".ssp" else export_container)


def _build_warnings(warnings: list):
    """A build log that keeps only the build's warnings (a binary shipped unpatched), for :func:`_warn`."""
    return lambda line: warnings.append(line.removeprefix("warning: ")) if line.startswith("warning: ") else None


def _load_for_export(args, suffix: str, what: str, warnings: list):
    """Scenario + overrides, validated against the FMUs (built if needed): (scenario, FMU paths, target)."""
    from ..runner import prepare_run

    scenario = scenario_from_args(args)
    prepared = prepare_run(scenario, _build_warnings(warnings))
    target = Path(args.output)
    if target.is_dir():
        raise InputError(f"-o {target}: is a directory; name the file to write")
    if not target.parent.is_dir():
        raise InputError(f"-o {target}: the folder {target.parent} does not exist")
    if target.suffix != suffix:
        raise InputError(f"-o {target}: {what} must end in {suffix}")
    return scenario, prepared.paths, target


def _defaults_note(scenario, args) -> str:
    given = sum(1 for inst in scenario.instances if inst.parameters)
    if args.defaults == "generic" or not given:
        return "the FMUs as built (generic defaults)"
    return f"{given} FMU{'s' if given > 1 else ''} built with the scenario's values as defaults"


def _export(args, suffix: str, what: str, write, contents) -> int:
    """Write the archive with ``write`` (:func:`pptc.export.ssp.export_ssp` or
    :func:`pptc.export.container.export_container`), say what it holds (``contents(scenario)``) and
    then its warnings."""
    warnings: list[str] = []
    scenario, paths, target = _load_for_export(args, suffix, what, warnings)
    write(scenario, paths, target, args.defaults, warnings.append)
    print(f"written {target}: {contents(scenario)}; {_defaults_note(scenario, args)}")
    _warn(warnings)
    return 0


def export_ssp(args) -> int:
    from ..export.ssp import export_ssp as write

    return _export(args, ".ssp", "an SSP archive", write,
                   lambda s: f"{len(s.instances)} components, {len(s.connections)} connections, step {s.step:g} s, "
                             f"0..{s.stop:g} s")


def export_container(args) -> int:
    from ..export.container import export_container as write

    return _export(args, ".fmu", "an FMU", write,
                   lambda s: f"{len(s.instances)} FMUs in one container, internal step {s.step:g} s")


def _warn(warnings: list) -> None:
    """The warnings of a written archive, one line each on stderr (a refused one shows its error alone)."""
    for message in warnings:
        print(f"warning: {message}", file=sys.stderr)
