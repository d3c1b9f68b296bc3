"""A run of a run folder's ``scenario.toml`` again: are its FMUs the ones that run used?

``pptc run RUN/scenario.toml`` reruns a run to the same results.csv, byte for byte - if its FMUs
are the same files. ``RUN/provenance.json`` records each FMU's SHA-256; when the scenario read
is a ``scenario.toml`` beside a ``provenance.json``, each instance's FMU is hashed and compared.
A different FMU (rebuilt since, or another file of that name) is a warning, not a refusal: an
FMU rebuilt from changed sources is what a user reruns to see. The warning goes where the
unconnected inputs' do (stderr before the first step, summary.json's ``warnings``), and the new
run's provenance.json records the new hashes.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..results.provenance import sha256

__all__ = ["changed_fmu_warnings"]


def changed_fmu_warnings(scenario, paths: dict) -> list[str]:
    """One line per instance whose FMU differs from the one the recorded run used."""
    source = Path(scenario.source) if scenario.source else None
    if source is None or source.name != "scenario.toml":
        return []
    try:
        recorded = json.loads((source.parent / "provenance.json").read_text(encoding="utf-8"))["fmus"]
    except (OSError, ValueError, KeyError, TypeError):
        return []
    warnings = []
    for name, path in paths.items():
        then = recorded.get(name, {}).get("sha256") if isinstance(recorded, dict) else None
        if not isinstance(then, str):
            continue
        now = sha256(path)
        if now != then:
            warnings.append(f"instances.{name}: {Path(path).name} is not the FMU the run in {source.parent} used "
                            f"(SHA-256 {then[:12]}... then, {now[:12]}... now): the results may differ from that run's")
    return warnings
