#!/usr/bin/env python3
"""Print a pip constraints file pinning each of the project's dependencies (pyproject.toml's
[project] dependencies) to its lower bound: `name==X` for `name>=X` (and for an exact `name==X`). CI's lowest-versions job
installs with it (`pip install --constraint FILE ...`); the standard library only."""

import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REQUIREMENT = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)(\[[^\]]*\])?\s*(.*)$")


def lower_bounds(requirements: list[str]) -> list[str]:
    pins = []
    for requirement in requirements:
        name, _, specifiers = REQUIREMENT.match(requirement.split(";")[0]).groups()
        lows = [s.strip()[2:].strip() for s in specifiers.split(",") if s.strip().startswith((">=", "=="))]
        if not lows:
            sys.exit(f"{requirement!r} has no lower bound (>= or ==): the lowest-versions job needs one")
        pins.append(f"{name}=={lows[0]}")
    return pins


if __name__ == "__main__":
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    print("\n".join(lower_bounds(project["dependencies"])))
