"""Hostile corpus, values side: a scenario that would record nothing, and studies whose values their
parameters cannot take (a relative factor < 0, a factor 0 of a parameter declared > 0, an Integer given 2.5 or drawn by a Monte Carlo, a
value outside the min/max the FMU declares), each refused before anything runs: exit 2, one line
naming the key (the axis's value), no traceback, nothing written.
"""

import zipfile
from pathlib import Path

import pytest

from pptc.cli import main

pytestmark = pytest.mark.faults


def _tree(root: Path):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def refused(capsys, tmp_path, monkeypatch, argv, *words):
    """``pptc argv`` in tmp_path/work: exit 2, one stderr line holding ``words``, nothing made."""
    work = tmp_path / "work"
    work.mkdir(exist_ok=True)
    monkeypatch.chdir(work)
    before = _tree(tmp_path)
    capsys.readouterr()
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, (argv, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err + out, err
    for word in words:
        assert word in lines[0], (word, lines[0])
    assert _tree(tmp_path) == before, "a refusal wrote files"
    return lines[0]


# -- [output] record = [] --------------------------------------------------------------------------
RECORD_NOTHING = """[experiment]
stop = 0.1
step = 0.01
[instances.plant]
fmu = "PptcPlantExample1"
[output]
record = []
{analysis}"""


@pytest.mark.parametrize("analysis", ["", '[[analysis]]\nlabel = "L"\n', '[[analysis]]\n',
                                      '[[analysis]]\nlabel = "A"\n[[analysis]]\nlabel = "B"\n'])
@pytest.mark.parametrize("command", ["run", "sweep"])
def test_a_scenario_that_records_nothing_is_refused(tmp_path, capsys, monkeypatch, analysis, command):
    scenario = tmp_path / "s.toml"
    scenario.write_text(RECORD_NOTHING.format(analysis=analysis))
    if command == "run":
        argv = ["run", str(scenario), "--out", str(tmp_path / "work" / "r")]
    else:
        study = tmp_path / "st.toml"
        study.write_text('scenario = "s.toml"\n[[sweep]]\n[[sweep.axis]]\nparameter = "plant.iota"\nvalues = [3.0]\n')
        argv = ["sweep", str(study), "--no-figures"]
    refused(capsys, tmp_path, monkeypatch, argv, "output.record", "record nothing")


def test_an_empty_record_with_an_analysis_signal_records_that_signal(tmp_path, capsys, built_fmus):
    scenario = tmp_path / "s.toml"
    scenario.write_text(RECORD_NOTHING.format(analysis='[[analysis]]\nlabel = "L"\ny = "plant.x1"\n'))
    out = tmp_path / "r"
    assert main(["run", str(scenario), "--out", str(out), "--no-figures", "--quiet"]) == 0, capsys.readouterr().err
    assert (out / "results.csv").read_text().splitlines()[0] == "time,plant.x1"


# -- study values against their parameters ----------------------------------------------------------
PLANT_BASE = """[experiment]
stop = 0.05
step = 0.01
[instances.plant]
fmu = "PptcPlantExample1"
parameters = {{ iota = 3.0 }}
"""

TYPES_BASE = """[experiment]
stop = 0.05
step = 0.01
[instances.t]
fmu = "{fmu}"
"""

PLANT_STUDIES = [
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "plant.hbar"\nrelative = true\nvalues = [1.0, 0.0]\n',
     "sweep[0].axis[0].values[1]", "(it must be > 0)"),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "plant.iota"\nrelative = true\nvalues = [-0.5]\n',
     "sweep[0].axis[0].values[0]", "got -0.5"),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "plant.iota"\nvalues = [3.0]\n[[sweep]]\nname = "b"\n[[sweep.axis]]\n'
     'parameter = ["plant.iota", "plant.hbar"]\nrelative = true\nvalues = [1.0, -1e-300]\n',
     "sweep[1].axis[0].values[1]", "relative factors"),
    ('[[montecarlo]]\nsamples = 3\n[[montecarlo.axis]]\nparameter = "plant.hbar"\nrelative = true\nlow = 0.0\n'
     'high = 2.0\n', "montecarlo[0].axis[0].low", "(it must be > 0)"),
    ('[[montecarlo]]\nsamples = 3\n[[montecarlo.axis]]\nparameter = "plant.iota"\nrelative = true\nlow = -0.1\n'
     'high = 2.0\n', "montecarlo[0].axis[0].low", "relative factors must be >= 0"),
]

TYPES_STUDIES = [
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "t.n_par"\nvalues = [1, 2.5]\n', "sweep[0].axis[0].values[1]",
     "is not an integer"),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "t.n_par"\nvalues = [2.0]\n', "sweep[0].axis[0].values[0]",
     "not an integer"),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "t.n_par"\nrelative = true\nvalues = [0.5]\n',
     "sweep[0].axis[0].values[0]", "not an integer"),
    ('[[montecarlo]]\nsamples = 3\n[[montecarlo.axis]]\nparameter = "t.n_par"\nlow = 1\nhigh = 4\n',
     "montecarlo[0].axis[0].low", "draws real numbers"),
    ('[run.parameters]\n"t.n_par" = 1.5\n[[sweep]]\n[[sweep.axis]]\nparameter = "t.mode_par"\nvalues = [1]\n',
     "run.parameters.t.n_par", "not an integer"),
]


@pytest.mark.parametrize("text, key, words", PLANT_STUDIES, ids=[f"plant{i}" for i in range(len(PLANT_STUDIES))])
def test_relative_factors_at_or_below_zero_are_refused_naming_the_axis(tmp_path, capsys, monkeypatch, built_fmus,
                                                                       text, key, words):
    (tmp_path / "base.toml").write_text(PLANT_BASE.format())
    study = tmp_path / "st.toml"
    study.write_text('scenario = "base.toml"\n' + text)
    refused(capsys, tmp_path, monkeypatch, ["sweep", str(study), "--no-figures"], f": {key}: ", words)


@pytest.mark.parametrize("text, key, words", TYPES_STUDIES, ids=[f"types{i}" for i in range(len(TYPES_STUDIES))])
def test_values_an_integer_parameter_cannot_take_are_refused(tmp_path, capsys, monkeypatch, third_party_fmus,
                                                             text, key, words):
    (tmp_path / "base.toml").write_text(TYPES_BASE.format(fmu=third_party_fmus["types"]))
    study = tmp_path / "st.toml"
    study.write_text('scenario = "base.toml"\n' + text)
    refused(capsys, tmp_path, monkeypatch, ["sweep", str(study), "--no-figures"], f": {key}: ", words)


def _with_range(src: Path, dst: Path, variable: str, low: str | None, high: str | None) -> Path:
    """``src`` whose modelDescription declares ``min``/``max`` on ``variable``'s Real element."""
    import re

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                attrs = "".join(f' {k}="{v}"' for k, v in (("min", low), ("max", high)) if v is not None)
                text = re.sub(rf'(name="{variable}".*?<Real)', rf"\1{attrs}", text, count=1, flags=re.S)
                data = text.encode()
            zout.writestr(info, data)
    return dst


GAIN_CASES = [
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "g.gain"\nvalues = [1.0, 20.0]\n', "sweep[0].axis[0].values[1]",
     "above the maximum 10.0"),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "g.gain"\nvalues = [-1.0]\n', "sweep[0].axis[0].values[0]",
     "below the minimum 0.5"),
    ('[[montecarlo]]\nsamples = 4\n[[montecarlo.axis]]\nparameter = "g.gain"\nlow = 1.0\nhigh = 11.0\n',
     "montecarlo[0].axis[0].high", "above the maximum"),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "g.gain"\nrelative = true\nvalues = [1.0, 6.0]\n',
     "sweep[0].axis[0].values[1]", "12.0 is above the maximum"),
    ('[run.parameters]\n"g.gain" = 0.25\n[[sweep]]\n[[sweep.axis]]\nparameter = "g.gain"\nvalues = [1.0]\n',
     "run.parameters.g.gain", "below the minimum"),
]


@pytest.fixture
def ranged_gain(tmp_path, third_party_fmus):
    fmu = _with_range(third_party_fmus["gain"], tmp_path / "ranged_gain.fmu", "gain", "0.5", "10")
    (tmp_path / "base.toml").write_text(f'[experiment]\nstop = 0.05\nstep = 0.01\n[instances.g]\nfmu = "{fmu}"\n'
                                        f'parameters = {{ gain = 2.0 }}\n')
    return fmu


@pytest.mark.parametrize("text, key, words", GAIN_CASES, ids=[f"gain{i}" for i in range(len(GAIN_CASES))])
def test_values_outside_a_declared_range_are_refused_before_any_point(tmp_path, capsys, monkeypatch, ranged_gain,
                                                                      text, key, words):
    study = tmp_path / "st.toml"
    study.write_text('scenario = "base.toml"\n' + text)
    refused(capsys, tmp_path, monkeypatch, ["sweep", str(study), "--no-figures"], f": {key}: ", words)


@pytest.mark.parametrize("value, words", [("20.0", "above the maximum"), ("0.0", "below the minimum"),
                                          ("nan", "finite")])
def test_a_run_refuses_a_parameter_outside_the_declared_range(tmp_path, capsys, monkeypatch, ranged_gain, value,
                                                              words):
    argv = ["run", str(tmp_path / "base.toml"), "--set", f"g.gain={value}", "--out", str(tmp_path / "work" / "r")]
    refused(capsys, tmp_path, monkeypatch, argv, "g.gain", words)


def test_values_inside_the_range_run(tmp_path, capsys, monkeypatch, ranged_gain):
    study = tmp_path / "st.toml"
    study.write_text('scenario = "base.toml"\n[[sweep]]\n[[sweep.axis]]\nparameter = "g.gain"\nvalues = [0.5, 10.0]\n')
    monkeypatch.chdir(tmp_path)
    assert main(["sweep", str(study), "--no-figures", "--out", str(tmp_path / "st")]) == 0, capsys.readouterr().err


# -- the project's FMUs declare their parameters' ranges -------------------------------------------
def test_the_built_fmus_declare_their_ranges_and_stay_valid(built_fmus):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    from pptc.fmubuild.ranges import POSITIVE

    for name in ("PptcControllerN2", "PptcPlantExample1", "PptcReference"):
        path = built_fmus[name]
        assert validate_fmu(str(path)) == [], name
        ranges = {v.name: (v.min, v.max) for v in read_model_description(str(path)).modelVariables}
        if name.startswith("PptcController"):
            assert ranges["w2"] == (repr(POSITIVE), None) and ranges["k1"][0] == repr(POSITIVE)
            assert ranges["m"] == ("1", None) and ranges["violation_fraction"] == (repr(POSITIVE), "1.0")
            assert ranges["yr_amplitude"] == (None, None)          # any real: no range declared
        elif name.startswith("PptcPlant"):
            assert ranges["hbar"][0] == repr(POSITIVE) and ranges["iota"] == (None, None)     # iota > Lambda
        else:
            assert ranges["signal"] == ("0", "4") and ranges["zeta"] == ("0.0", None)


CONTROLLER_STUDIES = [
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "controller.w2"\nvalues = [0.05, 0.0]\n', "sweep[0].axis[0].values[1]",
     "below the minimum 5e-324 its FMU declares (it must be > 0)"),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "controller.k1"\nvalues = [-2.0]\n', "sweep[0].axis[0].values[0]",
     "must be > 0"),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "controller.violation_fraction"\nvalues = [1.5]\n',
     "sweep[0].axis[0].values[0]", "above the maximum 1.0"),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "controller.m"\nvalues = [0]\n', "sweep[0].axis[0].values[0]",
     "below the minimum 1.0"),
    ('[[montecarlo]]\nsamples = 3\n[[montecarlo.axis]]\nparameter = "controller.w3"\nlow = -0.1\nhigh = 0.2\n',
     "montecarlo[0].axis[0].low", "must be > 0"),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "reference.zeta"\nvalues = [-0.5]\n', "sweep[0].axis[0].values[0]",
     "below the minimum 0.0"),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "plant.hbar"\nvalues = [0.0]\n', "sweep[0].axis[0].values[0]",
     "must be > 0"),
]


@pytest.mark.parametrize("text, key, words", CONTROLLER_STUDIES,
                         ids=[f"declared{i}" for i in range(len(CONTROLLER_STUDIES))])
def test_a_study_outside_a_project_fmus_range_is_refused_before_any_point(tmp_path, capsys, monkeypatch, built_fmus,
                                                                          text, key, words):
    study = tmp_path / "st.toml"
    scenario = Path(__file__).resolve().parent.parent / "scenarios" / ("example2-square.toml" if "reference." in text
                                                                       else "example2.toml")
    study.write_text(f'scenario = "{scenario}"\n' + text)
    refused(capsys, tmp_path, monkeypatch, ["sweep", str(study), "--no-figures"], f": {key}: ", words)


def test_pptc_run_refuses_a_value_outside_a_declared_range_before_the_run(tmp_path, capsys, monkeypatch, built_fmus):
    scenario = Path(__file__).resolve().parent.parent / "scenarios" / "example2.toml"
    argv = ["run", str(scenario), "--set", "controller.w2=0", "--out", str(tmp_path / "work" / "r")]
    refused(capsys, tmp_path, monkeypatch, argv, "--set controller.w2=0", "must be > 0")


def test_the_api_refuses_a_scenario_that_records_nothing(tmp_path):
    import pptc
    from pptc.errors import InputError

    scenario = tmp_path / "s.toml"
    scenario.write_text(RECORD_NOTHING.format(analysis='[[analysis]]\nlabel = "L"\n'))
    with pytest.raises(InputError, match="output.record: is empty"):
        pptc.run(scenario, out=tmp_path / "r")
    assert not (tmp_path / "r").exists()
