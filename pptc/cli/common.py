"""What several commands share: the scenario with its overrides, ``--set`` values, FMU logs."""

from __future__ import annotations

import argparse
import sys

from ..errors import InputError
from ..master.system import ORDERS

__all__ = ["scenario_from_args", "parse_set", "positive_seconds", "add_experiment_options", "log_for", "RAW",
           "writable_folder"]

RAW = argparse.RawDescriptionHelpFormatter


def log_for(args):
    """Where build messages go: stdout (a warning, ``warning: ...``, to stderr), or nowhere with ``--quiet``."""
    if getattr(args, "quiet", False):
        return lambda *_: None
    return lambda line: print(line, file=sys.stderr if str(line).startswith("warning: ") else sys.stdout)


def add_experiment_options(parser, order_help: str = "master algorithm (overrides the scenario)") -> None:
    parser.add_argument("scenario", metavar="SCENARIO", help="scenario file (TOML)")
    parser.add_argument("--step", type=float, metavar="H", help="communication step in s (overrides the scenario)")
    parser.add_argument("--stop", type=float, metavar="T", help="stop time in s (overrides the scenario)")
    parser.add_argument("--order", choices=ORDERS, help=order_help)


def writable_folder(out, name: str, what: str):
    """``out`` (``--out``), else ``runs/<name>``, made and checked writable before anything runs.

    Raises
    ------
    pptc.errors.OutputError
        ``cannot write to the <what> folder: ...``, naming the folder.
    """
    from pathlib import Path

    from ..errors import OutputError

    folder = Path(out) if out else Path("runs") / name
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / ".pptc-write-test").write_text("")
        (folder / ".pptc-write-test").unlink()
    except OSError as exc:
        raise OutputError(f"cannot write to the {what} folder: {exc.strerror or exc}", folder) from None
    return folder


def positive_seconds(value, option: str):
    """``value`` if it is a time limit (seconds, at most :data:`pptc.config.tomlfile.MAX_TIME_LIMIT_S`), or None."""
    from ..config.tomlfile import time_limit_problem

    problem = None if value is None else time_limit_problem(value)
    if problem:
        raise InputError(f"{option} {value}: {problem}")
    return value


def parse_set(text: str):
    """``instance.parameter=value`` -> (name, value): int, float or true/false."""
    name, sep, raw = text.partition("=")
    if not sep or not name.strip():
        raise InputError(f"--set {text}: expected instance.parameter=value")
    raw = raw.strip()
    if raw.lower() in ("true", "false"):
        return name.strip(), raw.lower() == "true"
    for kind in (int, float):
        try:
            return name.strip(), kind(raw)
        except ValueError:
            pass
    raise InputError(f"--set {text}: {raw!r} is not a number or true/false")


def scenario_from_args(args):
    """The scenario file with the command line's overrides, validated after they are applied."""
    from ..fmubuild import BUILTIN_NAMES
    from ..config.scenario import load_scenario

    scenario = load_scenario(args.scenario, BUILTIN_NAMES)
    scenario = scenario.with_overrides(step=args.step, stop=args.stop, order=args.order,
                                       decimation=getattr(args, "decimation", None))
    if getattr(args, "set", None):
        values, texts = {}, {}
        for text in args.set:
            name, values[name] = parse_set(text)
            texts[name] = f"--set {text}"
        scenario = scenario.with_parameters(values, texts=texts)
    return scenario
