"""``pptc export-ssp`` and ``pptc export-container``: the scenario for other FMI tools."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from .common import RAW, add_experiment_options, scenario_from_args

__all__ = ["register", "export_ssp", "export_container"]

_COMMANDS = (("export-ssp", "an SSP 1.0 archive (SystemStructure.ssd + resources/*.fmu) for libcosim, Ecos, fmpy ...",
              ".ssp"),
             ("export-container", "one FMU (fmpy's container FMU) holding the closed loop", ".fmu"))


def register(sub) -> None:
    for name, what, ext in _COMMANDS:
        e = sub.add_parser(name, help=f"write the scenario as {what.split(' (')[0]}",
                           description=f"Write the scenario as {what}",
                           epilog=f"example:\n  pptc {name} scenarios/example1.toml -o example1{ext}",
                           formatter_class=RAW)
        add_experiment_options(e, order_help="recorded in the annotation")
        e.add_argument("-o", "--output", required=True, metavar=f"FILE{ext}", help="the file to write")
        e.set_defaults(func=export_ssp if ext == ".ssp" else export_container)


def _load_for_export(args, suffix: str, what: str):
    """Scenario + overrides, validated against the FMUs (built if needed): (scenario, FMU paths, target)."""
    from ..runner import prepare_run

    scenario = scenario_from_args(args)
    prepared = prepare_run(scenario, lambda *_: None)
    target = Path(args.output)
    if target.is_dir():
        raise InputError(f"-o {target}: is a directory; name the file to write")
    if not target.parent.is_dir():
        raise InputError(f"-o {target}: the folder {target.parent} does not exist")
    if target.suffix != suffix:
        raise InputError(f"-o {target}: {what} must end in {suffix}")
    return scenario, prepared.paths, target


def export_ssp(args) -> int:
    from ..export.ssp import export_ssp as write

    scenario, paths, target = _load_for_export(args, ".ssp", "an SSP archive")
    write(scenario, paths, target)
    print(f"written {target}: {len(scenario.instances)} components, {len(scenario.connections)} connections, "
          f"step {scenario.step:g} s, 0..{scenario.stop:g} s")
    return 0


def export_container(args) -> int:
    from ..export.container import export_container as write

    scenario, paths, target = _load_for_export(args, ".fmu", "an FMU")
    write(scenario, paths, target)
    print(f"written {target}: {len(scenario.instances)} FMUs in one container, internal step {scenario.step:g} s")
    return 0
