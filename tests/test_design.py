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
    for seed in ("-1", str(2**32)):
        done = _pptc("design", str(plant), "--out", str(tmp_path / "s.toml"), "--seed", seed)
        assert done.returncode == 2 and "seed" in done.stderr and "Traceback" not in done.stderr, done.stderr
    for stop in ("0.0005", "0"):
        done = _pptc("design", str(plant), "--out", str(tmp_path / "s.toml"), "--stop", stop)
        assert done.returncode == 2 and "--stop" in done.stderr and "Traceback" not in done.stderr, done.stderr
    one = tmp_path / "one.toml"
    one.write_text('name = "One"\nf = ["-x1"]\ng = ["1"]\nx0 = [0]\n')
    done = _pptc("design", str(one), "--out", str(tmp_path / "s.toml"))
    assert done.returncode == 2 and "order 1" in done.stderr and "Traceback" not in done.stderr, done.stderr
    existing = tmp_path / "exists.toml"
    existing.write_text("")
    done = _pptc("design", str(plant), "--out", str(existing))
    assert done.returncode == 2 and "--force" in done.stderr and existing.read_text() == ""
    done = _pptc("design", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "x.toml"))
    assert done.returncode == 2 and "Traceback" not in done.stderr


def test_the_flexible_joint_design_holds_through_the_fmus(tmp_path):
    """Plant F (a stiff link inside the chain, g2 = 1000, a 5 N.m actuator): no design of the grid holds; the
    random search and its refinement find one at a shorter step, which holds through the FMUs within the
    actuator and without chatter."""
    from pptc.designer.search import CHATTER

    done, scenario = _design(tmp_path, PLANTS / "flexible_joint.toml", "controller.yr_amplitude=0.3",
                             "controller.yr_frequency=2", "controller.w2=0.02", "controller.w3=1")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "random search" in done.stdout and "validation" in done.stdout
    data = tomllib.loads(scenario.read_text())
    params = data["instances"]["controller"]["parameters"]
    assert params["g2"] == 1000.0 and params["g4"] == 250.0 and params["limits_known"] is True
    assert data["experiment"]["step"] < 1e-3                   # the plant needs a shorter step than 1 ms
    run = _pptc("run", str(scenario), "--out", str(tmp_path / "run"), "--no-figures", "--no-report", "--quiet")
    assert run.returncode == 0, run.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["max_bound_ratio"] < 1.0
    assert summary["max_abs_v"] <= 5.0
    assert summary["v_total_variation_per_s"] <= CHATTER * 10.0


def test_a_plant_no_design_holds_on_is_written_and_says_so(tmp_path):
    """An arm whose actuator cannot give the torque the reference needs (iota * 0.3 N.m < the 2.2 N.m that
    gravity asks at 0.5 rad): exit 3, the best of the search written, its header saying so."""
    text = (PLANTS / "arm_limited.toml").read_text()
    weak = tmp_path / "weak_arm.toml"
    weak.write_text(text.replace("v_min = -1.5", "v_min = -0.3").replace("v_max = 1.5", "v_max = 0.3"))
    done, scenario = _design(tmp_path, weak, "controller.yr_amplitude=0.5")
    assert done.returncode == 3, done.stdout + done.stderr
    assert scenario.exists() and "held on 0 of" in scenario.read_text()


def test_the_random_designs_are_seeded_and_within_their_ranges():
    from pptc.designer.rule import RANDOM_RANGES, random_candidates

    first, again, other = (random_candidates(4, 200, seed) for seed in (5, 5, 6))
    assert first == again and first != other
    for c in first:
        assert len(c.k) == 4 and RANDOM_RANGES["k1"][0] * 0.999 <= c.k[0] <= RANDOM_RANGES["k1"][1] * 1.001
        assert all(RANDOM_RANGES["k_inner"][0] * 0.999 <= k <= RANDOM_RANGES["k_inner"][1] * 1.001 for k in c.k[2:])
        assert RANDOM_RANGES["r"][0] * 0.999 <= c.r <= RANDOM_RANGES["r"][1] * 1.001
    assert len({c.k[3] for c in first}) > 150                 # each gain drawn on its own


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
