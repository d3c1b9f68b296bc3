"""Provenance in every run folder: the scenario as run repeats the run byte for byte; the
parameters are those the FMUs hold after initialization; versions and SHA-256 are recorded."""

import hashlib
import json
import subprocess
import sys
from pathlib import Path

from pptc.cli import main

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def test_kept_scenario_repeats_the_run_byte_for_byte(tmp_path, built_fmus):
    first, again = tmp_path / "first", tmp_path / "again"
    argv = ["run", str(SCENARIOS / "example1.toml"), "--out", str(first), "--stop", "1.5", "--step", "2e-3",
            "--order", "jacobi", "--set", "controller.k1=40", "--set", "plant.iota=2.5", "--decimation", "3",
            "--quiet", "--no-figures"]
    assert main(argv) == 0
    assert (first / "scenario.toml").is_file() and (first / "provenance.json").is_file()
    prov = json.loads((first / "provenance.json").read_text())
    assert prov["command"] == ["pptc", *argv]
    # the effective parameters are read from the FMUs: the --set values and the FMU's own defaults
    assert prov["parameters"]["controller"]["k1"] == 40.0
    assert prov["parameters"]["plant"]["iota"] == 2.5
    assert prov["parameters"]["controller"]["w1"] == 0.3          # not in the scenario: the FMU's default
    assert prov["parameters"]["plant"]["max_substep"] == 0.00025
    assert set(prov["versions"]) >= {"pptc", "python", "fmpy", "pythonfmu", "numpy"}
    assert all(prov["versions"][k] for k in ("pptc", "python", "fmpy", "pythonfmu", "numpy"))
    for name, fmu in prov["fmus"].items():
        assert fmu["sha256"] == hashlib.sha256(Path(fmu["path"]).read_bytes()).hexdigest()
    assert prov["units"]["plant.x1"] == "1"
    # the kept scenario, run from another folder, with no option at all
    assert main(["run", str(first / "scenario.toml"), "--out", str(again), "--quiet", "--no-figures"]) == 0
    assert (first / "results.csv").read_bytes() == (again / "results.csv").read_bytes()
    prov2 = json.loads((again / "provenance.json").read_text())
    assert prov2["parameters"] == prov["parameters"] and prov2["fmus"] == prov["fmus"]
    assert (first / "scenario.toml").read_text().splitlines()[2:] == (again / "scenario.toml").read_text().splitlines()[2:]


def test_provenance_of_the_console_command(tmp_path, built_fmus):
    """The installed command records what was typed (program name pptc, then the arguments)."""
    out = tmp_path / "run"
    subprocess.run([sys.executable, "-m", "pptc.cli", "run", str(SCENARIOS / "example2.toml"), "--stop", "0.2",
                    "--out", str(out), "--quiet", "--no-figures"], check=True, timeout=300)
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["command"][:2] == ["pptc", "run"] and prov["command"][-1] == "--no-figures"
    assert prov["parameters"]["plant"]["iota"] > prov["parameters"]["plant"]["Lambda"]


def test_a_bundled_pythonfmu_is_not_taken_for_the_installed_one(monkeypatch):
    """pythonfmu's binary may import the copy an FMU bundles (resources/pythonfmu): its
    __version__ is not the installed distribution's."""
    import sys
    import types
    from importlib import metadata

    from pptc.results import provenance

    fake = types.ModuleType("pythonfmu")
    fake.__file__ = "/tmp/pptc-fmu-123-abc/resources/pythonfmu/__init__.py"
    fake.__version__ = "0.0.0-bundled"
    monkeypatch.setitem(sys.modules, "pythonfmu", fake)
    assert provenance.versions(fresh=True)["pythonfmu"] == metadata.version("pythonfmu")
