"""Shared by the host examples (fmugym_run.py, fmuloader_run.py): their command line and the
scenario's parameters per instance."""

import argparse
import tomllib
from pathlib import Path

from _common import SCENARIO


def arguments(doc: str, fmi: bool = False) -> argparse.Namespace:
    """``stop`` (default 10 s), ``scenario`` (default the shipped Example 1) and, with ``fmi``,
    ``fmi`` (2 or 3) from the command line."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("stop", nargs="?", type=float, default=10.0)
    parser.add_argument("--scenario", default=str(SCENARIO),
                        help="an Example 1 scenario whose parameters are set (default: the shipped one)")
    if fmi:
        parser.add_argument("--fmi", type=int, choices=(2, 3), default=2)
    return parser.parse_args()


def instance_parameters(path) -> dict:
    """``{instance: {parameter: value}}`` of every parameter the scenario at ``path`` sets."""
    data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    return {instance: dict(spec.get("parameters", {})) for instance, spec in data["instances"].items()}
