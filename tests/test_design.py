"""``pptc design PLANT.toml --out SCENARIO.toml``: a starting design that runs as written (docs/design.md).

The design is searched on the batch engine; these tests run the scenario it writes through the FMU
co-simulation (fmpy) and check the funnel held there, within the actuator, on plants the search never
saw tuned by hand: the motor-driven link (gains inside the chain, a 24 V actuator) and Example 2."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PLANTS = ROOT / "scenarios" / "plants"


def _pptc(*args, timeout=900):
    return subprocess.run([sys.executable, "-m", "pptc.cli", *args], capture_output=True, text=True, timeout=timeout)


def _design(tmp_path, plant: Path, *sets, name="design.toml"):
    out = tmp_path / "designs" / name
    args = ["design", str(plant), "--out", str(out), "--workers", "1", "--stop", "10"]
    for s in sets:
        args += ["--set", s]
    return _pptc(*args), out


@pytest.mark.parametrize("plant, sets, range_", [
    (PLANTS / "motor_link.toml", ("controller.yr_amplitude=0.5", "controller.w1=0.5", "controller.w2=0.04",
                                  "controller.w3=1"), 24.0),
    (ROOT / "plant" / "examples" / "example2.toml", ("controller.yr_amplitude=0.4",), None),
], ids=["motor_link", "example2"])
def test_the_design_holds_through_the_fmus(tmp_path, plant, sets, range_):
    done, scenario = _design(tmp_path, plant, *sets)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "fresh check: holds on" in done.stdout
    data = tomllib.loads(scenario.read_text())
    params = data["instances"]["controller"]["parameters"]
    assert data["instances"]["plant"]["fmu"].endswith(plant.name)
    if range_ is not None:                      # the plant's gains and limits are the controller's
        assert params["limits_known"] is True and params["v_max"] == range_ and params["g2"] == 5.0
    run = _pptc("run", str(scenario), "--out", str(tmp_path / "run"), "--no-figures", "--no-report", "--quiet")
    assert run.returncode == 0, run.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["max_bound_ratio"] < 1.0
    if range_ is not None:
        assert summary["max_abs_v"] <= range_


def test_bad_input_is_one_line(tmp_path):
    plant = ROOT / "plant" / "examples" / "example2.toml"
    for sets, expected in ((("controller.w2=-1",), "w2"), (("controller.kk1=1",), "did you mean 'k1'"),
                           (("plant.iota=2",), "controller.NAME=VALUE")):
        done, _ = _design(tmp_path, plant, *sets)
        assert done.returncode == 2 and expected in done.stderr and "Traceback" not in done.stderr, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
    existing = tmp_path / "exists.toml"
    existing.write_text("")
    done = _pptc("design", str(plant), "--out", str(existing))
    assert done.returncode == 2 and "--force" in done.stderr and existing.read_text() == ""
    done = _pptc("design", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "x.toml"))
    assert done.returncode == 2 and "Traceback" not in done.stderr


def test_a_plant_no_design_holds_on_is_written_and_says_so(tmp_path):
    """The flexible joint (docs/design.md, where the rule fails): exit 3, the best of the search written."""
    done, scenario = _design(tmp_path, PLANTS / "flexible_joint.toml", "controller.yr_amplitude=0.3",
                             "controller.yr_frequency=2", "controller.w2=0.02", "controller.w3=1")
    assert done.returncode == 3, done.stdout + done.stderr
    assert scenario.exists() and "held on 0 of" in scenario.read_text()


def test_the_python_api_designs_as_the_command(tmp_path):
    import pptc

    result = pptc.design(ROOT / "plant" / "examples" / "example2.toml", tmp_path / "e2.toml",
                         set={"controller.yr_amplitude": 0.4}, stop=5.0, workers=1)
    assert result.held == result.points and result.fresh_held <= result.fresh == 33
    assert (tmp_path / "e2.toml").exists() and result.parameters["yr_amplitude"] == 0.4
    with pytest.raises(pptc.PptcError):
        pptc.design(ROOT / "plant" / "examples" / "example2.toml", tmp_path / "e2.toml")     # exists
    with pytest.raises(pptc.PptcError):
        pptc.design(ROOT / "plant" / "examples" / "example2.toml", tmp_path / "x.toml", set={"plant.iota": 2.0})
