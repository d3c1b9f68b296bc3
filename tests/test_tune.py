"""``pptc tune``: the tuning file's checks, the search's determinism, its files and the
final check through the FMUs."""

import csv
import json
from pathlib import Path

import pytest

from pptc.fmubuild import BUILTIN_NAMES
from pptc.cli import main
from pptc.config.scenario import load_scenario
from pptc.config.tune import load_tune
from pptc.errors import InputError, ScenarioError
from pptc.studies.tune import check_tune

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

SMALL = f'''name = "small"
scenario = "{SCENARIOS / 'example2.toml'}"
seed = 5
[run]
stop = 2.0
decimation = 10
[[tune]]
parameter = "controller.k1"
low = 0.5
high = 50.0
scale = "log"
[[tune]]
parameter = ["controller.r1", "controller.r2"]
low = 0.05
high = 5.0
scale = "log"
[objective]
rms_e1_last_10s = 1.0
max_abs_v = 1e-4
[robustness]
samples = 3
seed = 2
[[robustness.axis]]
parameter = "plant.iota"
low = 0.7
high = 1.3
relative = true
[budget]
evaluations = 24
population = 6
'''


def _write(tmp_path, text, name="t.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("change, key", [
    (("[budget]", "[budget]\nsurprise = 1"), "budget"),
    (('low = 0.5\n', 'low = 60.0\n'), "tune[0].high"),
    (('low = 0.05', 'low = 0.0'), "tune[1].low"),
    (('max_abs_v = 1e-4', 'max_abs_v = -1.0'), "objective.max_abs_v"),
    (('max_abs_v = 1e-4', 'max_abs_v = 1e-4\nwobble = 1.0'), "objective"),
    (('parameter = "controller.k1"', 'parameter = "plant.iota"'), "tune[0].parameter"),
    (('low = 0.7', 'lo = 0.7'), "robustness.axis[0]"),
    (('population = 6', 'population = 2'), "budget.population"),
    (('[run]', '[run]\nengine = "fmu"'), "run.engine"),
    (('seed = 5', 'seed = -1'), "seed"),
])
def test_a_mistake_in_a_tuning_file_names_its_key(tmp_path, change, key):
    path = _write(tmp_path, SMALL.replace(*change, 1))
    with pytest.raises(ScenarioError) as info:
        load_tune(path, BUILTIN_NAMES)
    assert info.value.key.startswith(key), (info.value.key, str(info.value))


def test_a_parameter_the_fmu_lacks_or_an_integer_one_is_refused_before_anything_runs(tmp_path):
    for name, words in (("controller.kk1", "no parameter"), ("controller.m", "Integer")):
        path = _write(tmp_path, SMALL.replace('"controller.k1"', f'"{name}"'))
        with pytest.raises(ScenarioError) as info:
            check_tune(load_tune(path, BUILTIN_NAMES), BUILTIN_NAMES)
        assert info.value.key == "tune[0].parameter" and words in str(info.value)


def test_a_scenario_the_batch_engine_cannot_run_is_one_line(tmp_path):
    scenario = (SCENARIOS / "example2.toml").read_text().replace('order = "gauss-seidel"', 'order = "jacobi"')
    base = _write(tmp_path, scenario, "jacobi.toml")
    path = _write(tmp_path, SMALL.replace(str(SCENARIOS / "example2.toml"), str(base)))
    with pytest.raises(InputError) as info:
        check_tune(load_tune(path, BUILTIN_NAMES), BUILTIN_NAMES)
    assert "jacobi" in str(info.value) and "\n" not in str(info.value)


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_same_seed_same_result_and_the_tuned_scenario_runs(tmp_path, capsys):
    path = _write(tmp_path, SMALL)
    codes = [main(["tune", str(path), "--out", str(tmp_path / "a"), "--workers", "1", "--quiet"]),
             main(["tune", str(path), "--out", str(tmp_path / "b"), "--workers", "2", "--quiet", "--no-check"])]
    a, b = (json.loads((tmp_path / x / "tune.json").read_text()) for x in "ab")
    assert a["best"] == b["best"] and a["evaluations"] == b["evaluations"] == 24
    assert [r["objective"] for r in _rows(tmp_path / "a" / "designs.csv")] == \
           [r["objective"] for r in _rows(tmp_path / "b" / "designs.csv")]         # chunking changes nothing
    # the start (the FMU's defaults k1 = 2, r = 1) is in the first generation: the best is no worse
    assert a["start"] == {"controller.k1": 2.0, "controller.r1": 1.0, "controller.r2": 1.0}
    start_value = next(float(r["objective"]) for r in _rows(tmp_path / "a" / "designs.csv")   # (log10 and back)
                       if abs(float(r["controller.k1"]) - 2.0) < 1e-12 and abs(float(r["controller.r1"]) - 1.0) < 1e-12)
    assert a["best"]["objective"] <= start_value
    tuned = load_scenario(tmp_path / "a" / "tuned.toml", BUILTIN_NAMES)
    controller = next(i for i in tuned.instances if i.name == "controller")
    assert controller.parameters["k1"] == a["best"]["values"]["controller.k1"]
    assert tuned.stop == 2.0                       # the tuning's horizon: what was checked is what runs
    # the check through the FMUs ran every draw, and its outcome is the exit status
    check = a["check"]
    assert check["engine"] == "fmu" and check["draws"] == 3
    assert codes[0] == (0 if check["held"] == 3 else 3)
    assert len(_rows(tmp_path / "a" / "check" / "points.csv")) == 3
    assert main(["run", str(tmp_path / "a" / "tuned.toml"), "--out", str(tmp_path / "run"), "--quiet",
                 "--no-figures"]) == 0


def test_a_bad_tuning_file_is_one_line_and_exit_2(tmp_path, capsys):
    path = _write(tmp_path, SMALL.replace("[budget]", "[budget]\nsurprise = 1"))
    assert main(["tune", str(path), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert "budget" in err and "surprise" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "x").exists()
