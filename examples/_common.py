"""Shared by the example scripts: the shipped Example 1 scenario and exporting it with pptc."""

import subprocess
import sys
import tomllib
from pathlib import Path

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "example1.toml"


def pptc(*args):
    """Run the pptc command line with this interpreter (so the venv that has pptc is used)."""
    subprocess.run([sys.executable, "-m", "pptc.cli", *map(str, args)], check=True)


def scenario_parameters(path=SCENARIO):
    """{"instance.parameter": value} of every parameter the scenario sets."""
    data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    return {f"{inst}.{name}": value for inst, spec in data["instances"].items()
            for name, value in spec.get("parameters", {}).items()}
