"""``pptc build --fmi 3``: the FMI 3.0 versions into the fmi3/ subfolder of the FMU folder, or into
``--out DIR`` itself, with --plant, --controller-order and --reference-table."""

from __future__ import annotations

from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from pptc.cli import main

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.xdist_group("fmi3")


def _fmi(path) -> str:
    return read_model_description(str(path)).fmiVersion


def test_build_fmi3_defaults_and_controller_order(tmp_path, capsys):
    assert main(["build", "--fmi", "3", "--out", str(tmp_path), "--controller-order", "4"]) == 0
    out = capsys.readouterr().out
    assert out.count("built: ") == 1 and str(tmp_path / "PptcControllerN4.fmu") in out
    assert [p.name for p in tmp_path.iterdir()] == ["PptcControllerN4.fmu"]     # --out names the folder
    path = tmp_path / "PptcControllerN4.fmu"
    assert _fmi(path) == "3.0" and validate_fmu(str(path)) == []
    names = {v.name for v in read_model_description(str(path)).modelVariables}
    assert {"x4", "k4", "theta4_norm", "time"} <= names and "x5" not in names
    assert main(["build", "--fmi", "3", "--out", str(tmp_path), "--controller-order", "4"]) == 0
    assert "up to date" in capsys.readouterr().out
    assert main(["build", "--fmi", "3", "--out", str(tmp_path), "--quiet"]) == 0
    assert sorted(p.stem for p in tmp_path.glob("*.fmu")) == sorted(
        ["PptcControllerN2", "PptcControllerN3", "PptcControllerN4", "PptcPlantExample1", "PptcPlantExample2",
         "PptcReference"])
    assert all(_fmi(p) == "3.0" for p in tmp_path.glob("*.fmu"))


def test_build_fmi3_plant_description_and_reference_table(tmp_path, capsys):
    plant = ROOT / "scenarios" / "plants" / "example4.toml"
    assert main(["build", "--fmi", "3", "--out", str(tmp_path), "--plant", str(plant)]) == 0
    built = list(tmp_path.glob("*.fmu"))
    assert len(built) == 1 and _fmi(built[0]) == "3.0" and validate_fmu(str(built[0])) == []
    csv = tmp_path / "profile.csv"
    csv.write_text("time,value\n0,0\n1,1\n2,0.5\n")
    assert main(["build", "--fmi", "3", "--out", str(tmp_path), "--reference-table", str(csv),
                 "--name", "Profile3"]) == 0
    path = tmp_path / "Profile3.fmu"
    assert _fmi(path) == "3.0" and validate_fmu(str(path)) == []
    start = {v.name: v.start for v in read_model_description(str(path)).modelVariables}
    assert start["signal"] == "4"
    capsys.readouterr()
    # the FMI 2.0 build of the same table into another folder
    assert main(["build", "--out", str(tmp_path / "two"), "--reference-table", str(csv), "--name", "Profile3"]) == 0
    assert _fmi(tmp_path / "two" / "Profile3.fmu") == "2.0" and _fmi(path) == "3.0"


def test_build_fmi_errors_are_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["build", "--fmi", "4", "--out", str(tmp_path)])
    assert exc.value.code == 2
    assert "--fmi" in capsys.readouterr().err
    assert main(["build", "--fmi", "3", "--out", str(tmp_path), "--only", "PptcPlant"]) == 2
    err = capsys.readouterr().err
    assert "--only PptcPlant" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert main(["build", "--fmi", "3", "--out", str(tmp_path), "--controller-order", "9"]) == 2
    assert "--controller-order 9" in capsys.readouterr().err
