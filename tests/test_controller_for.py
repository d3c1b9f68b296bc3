"""``pptc build --controller-for PLANT.toml``: a controller FMU whose defaults are what the engineer knows
of the plant (its input gains, its actuator limits) and whose variables carry the plant's units; it runs
through fmpy exactly as the generic controller given the same values."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import fmpy
import pytest
from fmpy.validation import validate_fmu

ROOT = Path(__file__).resolve().parent.parent
PLANTS = ROOT / "scenarios" / "plants"


def _build(tmp_path, plant: str):
    done = subprocess.run([sys.executable, "-m", "pptc.cli", "build", "--controller-for", str(PLANTS / plant),
                           "--out", str(tmp_path / "fmus")], capture_output=True, text=True, timeout=600)
    return done


@pytest.fixture(scope="module")
def motor_controller(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("controller-for")
    done = _build(tmp, "motor_link.toml")
    assert done.returncode == 0, done.stderr
    return tmp / "fmus" / "PptcControllerForMotorLink.fmu"


def test_the_controller_for_a_plant_has_its_gains_limits_and_units(motor_controller):
    assert validate_fmu(str(motor_controller)) == []
    md = {v.name: v for v in fmpy.read_model_description(str(motor_controller)).modelVariables}
    assert [md[f"g{i}"].start for i in (1, 2, 3)] == ["1", "5", "10"] or \
        [float(md[f"g{i}"].start) for i in (1, 2, 3)] == [1.0, 5.0, 10.0]
    assert md["limits_known"].start in ("true", True)
    assert (float(md["v_min"].start), float(md["v_max"].start), float(md["v_rate_max"].start)) == (-24.0, 24.0, 2000.0)
    units = {name: md[name].unit for name in ("x1", "x2", "x3", "e1", "omega", "band_upper", "yr", "z3", "v",
                                               "v_max", "v_rate_max")}
    assert units == {"x1": "rad", "x2": "rad/s", "x3": "A", "e1": "rad", "omega": "rad", "band_upper": "rad",
                     "yr": "rad", "z3": "A", "v": "V", "v_max": "V", "v_rate_max": "V/s"}


def _scenario(tmp_path, controller: str, extra: str) -> Path:
    text = (ROOT / "scenarios" / "motor-link.toml").read_text()
    text = text.replace('fmu = "plants/motor_link.toml"', f'fmu = "{PLANTS / "motor_link.toml"}"')
    text = text.replace('fmu = "PptcControllerN3"', f'fmu = "{controller}"')
    text = text.replace(", g1 = 1.0, g2 = 5.0, g3 = 10.0 }", (", " + extra if extra else "") + " }")
    path = tmp_path / f"scenario-{abs(hash(controller)) % 1000}.toml"
    path.write_text(text)
    return path


def test_a_run_with_it_is_the_generic_controller_given_the_same_values(motor_controller, tmp_path):
    limits = "limits_known = true, v_min = -24.0, v_max = 24.0, v_rate_max = 2000.0"
    runs = {}
    for name, controller, extra in (("for", str(motor_controller), ""),
                                    ("generic", "PptcControllerN3", f"g1 = 1.0, g2 = 5.0, g3 = 10.0, {limits}")):
        scenario = _scenario(tmp_path, controller, extra)
        out = tmp_path / name
        done = subprocess.run([sys.executable, "-m", "pptc.cli", "run", str(scenario), "--out", str(out), "--stop", "2",
                               "--no-figures", "--quiet", "--set", "controller.k2=20", "--set", "controller.k3=20"],
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr
        runs[name] = (out / "results.csv").read_text().splitlines()
    assert runs["for"][1:] == runs["generic"][1:]          # every value of every row, to the digit
    assert max(abs(float(row.split(",")[7])) for row in runs["for"][1:]) <= 24.0     # controller.v


def test_a_gain_that_depends_on_the_state_is_taken_at_the_start_and_said_so(tmp_path):
    done = _build(tmp_path, "gains3.toml")
    assert done.returncode == 0, done.stderr
    assert "g_2 = 1 + 0.5*cos(x1) depends on the state" in done.stdout + done.stderr
    md = {v.name: v for v in fmpy.read_model_description(str(tmp_path / "fmus" / "PptcControllerForGainPlant3.fmu"))
          .modelVariables}
    assert float(md["g2"].start) == 1.5 and float(md["g3"].start) == 2.0 and md["limits_known"].start in ("false", False)


def test_a_plant_of_order_one_has_no_controller(tmp_path):
    plant = tmp_path / "first.toml"
    plant.write_text('name = "First"\nf = ["-x1"]\n')
    done = subprocess.run([sys.executable, "-m", "pptc.cli", "build", "--controller-for", str(plant), "--out",
                           str(tmp_path / "fmus")], capture_output=True, text=True, timeout=600)
    assert done.returncode == 2 and "order" in done.stderr and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
