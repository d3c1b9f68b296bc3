"""The master with FMI 3.0 FMUs: alone and mixed with FMI 2.0 ones, equal to the FMI 2.0 runs;
the scenario keys (``[experiment] fmi = 3``, ``fmu = "fmi3/<name>"``), archive checks, failures."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

import pptc
from pptc.cli import main
from pptc.errors import UnsafeFmuError
from pptc.master.archive import check_fmu_archive

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
pytestmark = pytest.mark.xdist_group("fmi3")


def variant(tmp_path, example, fmi=None, fmi3=(), name=None, start=None):
    """A copy of ``scenarios/<example>.toml`` with ``[experiment] fmi`` and/or ``fmi3/`` prefixes."""
    text = (SCENARIOS / f"{example}.toml").read_text()
    if fmi is not None:
        text = re.sub(r'(?m)^order = "gauss-seidel"$', f'order = "gauss-seidel"\nfmi = {fmi}', text, count=1)
    if start is not None:
        text = re.sub(r"(?m)^start = 0.0$", f"start = {start}", text, count=1)
    for fmu in fmi3:
        text, n = re.subn(rf'(?m)^fmu = "{fmu}"$', f'fmu = "fmi3/{fmu}"', text)
        assert n == 1, fmu
    path = tmp_path / f"{name or example}.toml"
    path.write_text(text)
    return path


def assert_equal_runs(a, b, tol=1e-12):
    assert a.names == b.names and a.status == b.status == "ok"
    assert np.array_equal(a.time, b.time)
    diff = max(float(np.max(np.abs(a[n] - b[n]))) for n in a.names)
    assert diff <= tol
    return diff


@pytest.mark.slow
@pytest.mark.parametrize("example, fmus", [("example1", ("PptcPlantExample1", "PptcControllerN3")),
                                           ("example2", ("PptcPlantExample2", "PptcControllerN2"))])
def test_fmi3_closed_loop_equals_fmi2(tmp_path, built_fmus, example, fmus):
    """The whole 50 s of each example, FMI 3.0 against FMI 2.0 (measured: identical, difference 0)."""
    fmi2 = pptc.run(SCENARIOS / f"{example}.toml")
    fmi3 = pptc.run(variant(tmp_path, example, fmi=3))
    assert fmi3.provenance["fmus"] != fmi2.provenance["fmus"]
    assert all("/fmi3/" in str(p) for p in _fmu_paths(fmi3))
    assert assert_equal_runs(fmi2, fmi3) == 0.0
    assert fmi3.summary["max_bound_ratio"] == fmi2.summary["max_bound_ratio"]


def _fmu_paths(result):
    return [fmu["path"] for fmu in result.provenance["fmus"].values()]


@pytest.mark.parametrize("order", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("fmi3", [("PptcPlantExample1",), ("PptcControllerN3",)], ids=["plant3", "controller3"])
def test_mixed_fmi2_and_fmi3_equals_fmi2(tmp_path, built_fmus, order, fmi3):
    """One FMU FMI 3.0, the other FMI 2.0, in both instance roles and both master orders."""
    fmi2 = pptc.run(SCENARIOS / "example1.toml", stop=2.0, order=order)
    mixed = pptc.run(variant(tmp_path, "example1", fmi3=fmi3), stop=2.0, order=order)
    versions = {Path(p).parent.name == "fmi3" for p in _fmu_paths(mixed)}
    assert versions == {True, False}
    assert assert_equal_runs(fmi2, mixed) == 0.0


def test_fmi3_reference_fmu_drives_the_loop(tmp_path, built_fmus):
    """Example 3's three-FMU loops (reference FMU too) in FMI 3.0 equal FMI 2.0 over 2 s."""
    fmi2 = pptc.run(SCENARIOS / "example3.toml", stop=2.0)
    fmi3 = pptc.run(variant(tmp_path, "example3", fmi=3), stop=2.0)
    assert assert_equal_runs(fmi2, fmi3) == 0.0


def test_rerun_from_provenance_and_cli(tmp_path, built_fmus, capsys):
    """pptc run of an FMI 3.0 scenario; its scenario.toml keeps ``fmi = 3`` and runs again to the same bytes."""
    out1, out2 = tmp_path / "r1", tmp_path / "r2"
    assert main(["run", str(variant(tmp_path, "example2", fmi=3)), "--stop", "1", "--out", str(out1), "--quiet",
                 "--no-figures"]) == 0
    written = (out1 / "scenario.toml").read_text()
    assert "\nfmi = 3\n" in written and 'fmu = "fmi3/PptcPlantExample2"' in written
    assert main(["run", str(out1 / "scenario.toml"), "--out", str(out2), "--quiet", "--no-figures"]) == 0
    assert (out1 / "results.csv").read_bytes() == (out2 / "results.csv").read_bytes()


def test_bound_violation_in_fmi3_as_in_fmi2(tmp_path, built_fmus):
    """Example 2 at h = 10 ms breaks the funnel: same status and time in FMI 3.0 as in FMI 2.0."""
    fmi2 = pptc.run(SCENARIOS / "example2.toml", step=0.01, stop=40)
    fmi3 = pptc.run(variant(tmp_path, "example2", fmi=3), step=0.01, stop=40)
    assert fmi2.status == fmi3.status == "bound_violated"
    assert fmi3.summary["t_end"] == fmi2.summary["t_end"]
    assert np.array_equal(fmi3["controller.e1"], fmi2["controller.e1"])
    assert "bound" in fmi3.summary["message"]


def test_invalid_parameter_in_fmi3_names_it(tmp_path, built_fmus, capsys):
    """A refused parameter is a user error (exit 2) naming it, as with the FMI 2.0 FMU."""
    scenario = variant(tmp_path, "example2", fmi=3)
    assert main(["run", str(scenario), "--stop", "0.1", "--set", "plant.iota=0.1", "--out", str(tmp_path / "r"),
                 "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "fmi3ExitInitializationMode returned error" in err and "iota must be > Lambda" in err
    assert len(err.strip().splitlines()) == 1


def test_a_start_other_than_zero_runs_as_in_fmi2(tmp_path, built_fmus):
    """The project's FMI 3.0 FMUs take fmi3EnterInitializationMode's start time (pptc.fmubuild.start_time):
    Example 2 from t = 0.1 (y_r = 0.4 sin t is not 0 there) equals its FMI 2.0 run; refused while the binary dropped the start time."""
    fmi2 = pptc.run(variant(tmp_path, "example2", start=0.1, name="late"), stop=0.6)
    fmi3 = pptc.run(variant(tmp_path, "example2", fmi=3, start=0.1), stop=0.6)
    assert fmi3.time[0] == 0.1 and len(fmi3.time) == 501
    assert fmi3["controller.yr"][0] == 0.4 * np.sin(0.1)
    assert assert_equal_runs(fmi2, fmi3) == 0.0


def test_start_other_than_zero_is_refused_for_a_pythonfmu3_binary_that_drops_it(tmp_path, built_fmus, capsys):
    """A pythonfmu3 FMU whose binary is pythonfmu3's as shipped (the start-time patch undone here) still
    starts at 0 whatever it is told: refused in one line, naming the instance and the remedy."""
    from pptc.fmubuild import build_all
    from pptc.fmubuild.start_time import passes_start_time_already
    from pptc.fmubuild.unload_hook import symbol_offset

    (built,) = build_all(built_fmus["PptcPlantExample2"].parent / "fmi3", names=["PptcPlantExample2"],
                         log=lambda *_: None, fmi=3)

    def unpatched(name, data):
        if name.endswith(".so") and passes_start_time_already(data):
            at = symbol_offset(data, b"fmi3EnterInitializationMode") + 13
            return data[:at] + b"\x08" + data[at + 1:]
        return data
    old = tmp_path / "OldPlant.fmu"
    with zipfile.ZipFile(built) as zin, zipfile.ZipFile(old, "w") as zout:
        for info in zin.infolist():
            zout.writestr(info, unpatched(info.filename, zin.read(info.filename)))
    scenario = variant(tmp_path, "example2", fmi=3, start=1.0)
    scenario.write_text(scenario.read_text().replace('fmu = "PptcPlantExample2"', f'fmu = "{old}"'))
    assert main(["run", str(scenario), "--stop", "1.5", "--out", str(tmp_path / "r"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "experiment.start" in err and "starts at t = 0" in err
    assert "instance plant (OldPlant.fmu)" in err and "pptc build --fmi 3" in err


def test_scenario_fmi_key_errors(tmp_path, capsys):
    bad = variant(tmp_path, "example2", fmi=4)
    assert main(["run", str(bad), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "experiment.fmi" in err and "2 or 3" in err and len(err.strip().splitlines()) == 1
    bad = variant(tmp_path, "example2", name="bad2")
    bad.write_text(bad.read_text().replace('fmu = "PptcControllerN2"', 'fmu = "fmi3/PptcControllerN9"'))
    assert main(["run", str(bad), "--out", str(tmp_path / "r")]) == 2
    assert "instances.controller.fmu" in capsys.readouterr().err


def _copy(src, dst, drop=(), add=()):
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            if not any(info.filename.startswith(d) for d in drop):
                zout.writestr(info, zin.read(info.filename))
        for name, data in add:
            zout.writestr(name, data)
    return dst


def test_fmi3_archives_pass_the_same_checks(tmp_path, built_fmus):
    from pptc.fmubuild import build_all

    (path,) = build_all(tmp_path, names=["PptcPlantExample2"], log=lambda *_: None, fmi=3)
    assert check_fmu_archive(path).fmiVersion == "3.0"
    with pytest.raises(UnsafeFmuError, match="outside the archive"):
        check_fmu_archive(_copy(path, tmp_path / "a.fmu", add=[("resources/../../evil.txt", b"x")]))
    with pytest.raises(UnsafeFmuError, match=r"no binary for this platform \(binaries/x86_64-linux/.*x86_64-windows"):
        check_fmu_archive(_copy(path, tmp_path / "b.fmu", drop=["binaries/x86_64-linux"]))
