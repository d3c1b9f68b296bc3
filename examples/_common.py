"""Shared by the example scripts: the shipped Example 1 scenario and exporting it with pptc."""

import subprocess
import sys
from pathlib import Path

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "example1.toml"


def pptc(*args):
    """Run the pptc command line with this interpreter (so the venv that has pptc is used)."""
    subprocess.run([sys.executable, "-m", "pptc.cli", *map(str, args)], check=True)
