"""Units of plant descriptions: the [units] table, checked, written into the plant
FMU's modelDescription (UnitDefinitions, each variable's unit) for FMI 2.0 and 3.0, shown by inspect."""

import json
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from pptc.cli import main
from pptc.plant import DescriptionError, load_description, parse_description

ARM = Path(__file__).resolve().parent.parent / "scenarios" / "plants" / "arm_limited.toml"
BASE = {"name": "U2", "f": ["0", "-a*x2"], "parameters": {"a": 1.0}, "v_max": 1.0, "v_rate_max": 2.0}
WANT = {"x1": "rad", "x2": "rad/s", "y": "rad", "v": "N.m", "aleph": "N.m", "v_applied": "N.m", "m": "kg",
        "l": "m", "b": "N.m.s/rad", "grav": "m/s2", "x1_0": "rad", "x2_0": "rad/s", "v0": "N.m", "aleph0": "N.m",
        "v_min": "N.m", "v_max": "N.m", "v_rate_max": "N.m/s", "max_substep": "s", "hbar": "1", "iota": "1",
        "Lambda": "1"}
"""Every variable of the limited arm's FMU and its unit: from [units], or following it, or the FMU's own."""


@pytest.mark.parametrize("units, where, message", [
    ({"x3": "m"}, "units.x3", "unknown key; did you mean 'x"),
    ({"alef": "N"}, "units.alef", "did you mean 'aleph'?"),
    ({"aa": "1/s"}, "units.aa", "did you mean 'a'?"),
    ({"v_max": "N"}, "units.v_max", "unknown key"),
    ({"x1": ""}, "units.x1", "unit string"),
    ({"x1": " rad"}, "units.x1", "unit string"),
    ({"x1": "rad\n"}, "units.x1", "unit string"),
    ({"x1": "m" * 65}, "units.x1", "at most 64"),
    ({"x1": 1}, "units.x1", "unit string"),
    ({"x1": "rad", "y": "deg"}, "units.y", "y = x1"),
])
def test_unit_errors_name_the_key(units, where, message):
    with pytest.raises(DescriptionError) as info:
        parse_description({**BASE, "units": units}, "u.toml")
    err = info.value
    assert err.where == where and message in err.problem and "\n" not in str(err), str(err)


def test_units_follow_their_variables():
    desc = parse_description({**BASE, "units": {"y": "m", "v": "V", "a": "1/s"}})
    units = desc.variable_units()
    assert units["x1"] == units["y"] == units["x1_0"] == "m" and "x2" not in units
    assert units["v_applied"] == units["v_max"] == units["v0"] == "V" and units["v_rate_max"] == "V/s"
    assert desc.to_data()["units"] == {"y": "m", "v": "V", "a": "1/s"}
    assert "units" not in parse_description(BASE).to_data()


@pytest.mark.parametrize("fmi", [2, 3])
def test_units_are_in_the_model_description(tmp_path, fmi):
    assert main(["build", "--plant", str(ARM), "--out", str(tmp_path), "--quiet", "--fmi", str(fmi)]) == 0
    fmu = tmp_path / "ArmPlantLimited.fmu"          # --out names the folder, FMI 3.0 too
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    got = {v.name: v.unit for v in md.modelVariables if v.name not in ("time", "error_message")}
    assert got == WANT
    assert {u.name for u in md.unitDefinitions} == set(WANT.values())
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    names = [u.get("name") for u in root.find("UnitDefinitions")]
    assert sorted(names) == sorted(set(WANT.values()))                  # each distinct unit once
    assert load_description(ARM).units["x2"] == "rad/s"


def test_inspect_shows_the_units(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PPTC_FMU_DIR", str(tmp_path))
    assert main(["inspect", str(ARM), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert {v["name"]: v["unit"] for v in info["variables"] if v["name"] != "error_message"} == WANT
    assert main(["inspect", str(ARM), "--causality", "output"]) == 0
    table = capsys.readouterr().out
    lines = table.splitlines()
    rule = next(i for i, line in enumerate(lines) if line and set(line) == {"-"})
    header, rows = lines[rule - 1], lines[rule + 1:-1]
    at = header.index(" unit ") + 1
    units = {row.split()[0]: row[at:].split()[0] for row in rows if not row.startswith("error_message ")}   # no unit
    assert units == {"x1": "rad", "x2": "rad/s", "y": "rad", "aleph": "N.m", "v_applied": "N.m"}
