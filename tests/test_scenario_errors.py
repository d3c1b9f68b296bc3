"""Malformed scenarios: exit code 2 and one line naming the file, the key path and the problem."""

import re

import pytest

from mini_scenario import BASE
from pptc.cli import main



def _edit(old, new, count=1):
    def f(text):
        assert old in text, old
        return text.replace(old, new, count)
    return f


CASES = [
    ("unknown top-level key", _edit('name = "mini"', 'nmae = "mini"'), "nmae", ["unknown key", "'name'"]),
    ("unknown experiment key", _edit("stop = 0.05", "stpo = 0.05"), "experiment.stpo", ["did you mean 'stop'"]),
    ("missing experiment", _edit("[experiment]", "[experimentt]"), "experimentt", ["unknown key", "'experiment'"]),
    ("missing step", _edit("step = 1e-3\n", ""), "experiment.step", ["is required"]),
    ("zero step", _edit("step = 1e-3", "step = 0.0"), "experiment.step", ["must be > 0"]),
    ("negative step", _edit("step = 1e-3", "step = -1e-3"), "experiment.step", ["must be > 0"]),
    ("step of wrong type", _edit("step = 1e-3", 'step = "fast"'), "experiment.step", ["finite number"]),
    ("boolean stop", _edit("stop = 0.05", "stop = true"), "experiment.stop", ["finite number"]),
    ("stop equals start", _edit("stop = 0.05", "stop = 0.0"), "experiment.stop", ["greater than"]),
    ("stop before start", _edit("start = 0.0", "start = 1.0"), "experiment.stop", ["greater than"]),
    ("step longer than the horizon", _edit("step = 1e-3", "step = 1.0"), "experiment.step", ["horizon"]),
    ("unknown order", _edit('order = "gauss-seidel"', 'order = "gauss"'), "experiment.order",
     ["did you mean 'gauss-seidel'"]),
    ("no instances", lambda t: re.sub(r"\[instances\.\w+\]\nfmu = .*\nparameters = .*\n", "", t), "instances",
     ["is required"]),
    ("instance without fmu", _edit('fmu = "PptcPlantExample2"\n', ""), "instances.plant.fmu", ["is required"]),
    ("misspelt built-in FMU", _edit("PptcPlantExample2", "PptcPlantExampel2"), "instances.plant.fmu",
     ["did you mean 'PptcPlantExample2'"]),
    ("missing FMU file", _edit('"PptcPlantExample2"', '"fmus/missing.fmu"'), "instances.plant.fmu",
     ["does not exist"]),
    ("unknown instance key", _edit("parameters = { iota", "paramters = { iota"), "instances.plant.paramters",
     ["did you mean 'parameters'"]),
    ("unknown parameter", _edit("{ iota = 3.1635 }", "{ iotta = 3.1635 }"), "instances.plant.parameters.iotta",
     ["has no parameter 'iotta'", "did you mean 'iota'", "pptc inspect"]),
    ("output given as a parameter", _edit("{ iota = 3.1635 }", "{ x1 = 0.1 }"), "instances.plant.parameters.x1",
     ["is not a parameter"]),
    ("string parameter value", _edit("{ iota = 3.1635 }", '{ iota = "big" }'), "instances.plant.parameters.iota",
     ["plant.iota is Real", "'big' (str) does not fit"]),
    ("float for an Integer parameter", _edit("{ m = 3 }", "{ m = 2.5 }"), "instances.controller.parameters.m",
     ["Integer", "2.5"]),
    ("boolean for a Real parameter", _edit("{ iota = 3.1635 }", "{ iota = true }"),
     "instances.plant.parameters.iota", ["Real", "does not fit"]),
    # FMI 2.0 lets a master set an output with initial="exact" (the plant's states, tested in
    # test_own_plant.py), not one with initial="calculated" such as y
    ("start value on a calculated output",
     _edit("parameters = { iota = 3.1635 }", "parameters = { iota = 3.1635 }\nstart = { y = 0.1 }"),
     "instances.plant.start.y", ["cannot be given a start value", "initial calculated"]),
    ("parameter refused by the FMU at initialization", _edit("{ iota = 3.1635 }", "{ iota = 0.2 }"),
     "instances.plant", ["iota must be > Lambda"]),
    ("connection from an unknown instance", _edit('from = "plant.x1"', 'from = "plnt.x1"'), "connections[0].from",
     ["unknown instance 'plnt'", "did you mean 'plant'"]),
    ("connection from an unknown variable", _edit('from = "plant.x1"', 'from = "plant.x9"'), "connections[0].from",
     ["no variable 'x9'"]),
    ("output to output", _edit('to = "controller.x1"', 'to = "controller.e1"'), "connections[0].to",
     ["controller.e1 is not an input"]),
    ("input to input", _edit('from = "plant.x1"', 'from = "controller.x2"'), "connections[0].from",
     ["controller.x2 is not an output"]),
    ("two sources for one input", _edit('to = "controller.x2"', 'to = "controller.x1"'), "connections[1].to",
     ["two sources"]),
    ("connection without to", _edit('to = "controller.x1"\n', ""), "connections[0].to", ["is required"]),
    ("connection name without a dot", _edit('from = "plant.x1"', 'from = "plantx1"'), "connections[0].from",
     ["instance.variable"]),
    ("connection with an unknown key", _edit('from = "plant.x1"', 'form = "plant.x1"'), "connections[0].form",
     ["did you mean 'from'"]),
    ("decimation zero", _edit("decimation = 1", "decimation = 0"), "output.decimation", ["positive integer"]),
    ("decimation fractional", _edit("decimation = 1", "decimation = 1.5"), "output.decimation",
     ["positive integer"]),
    ("record of an unknown variable", _edit('"plant.x1", "controller.v"', '"plant.x1", "plant.alef"'),
     "output.record[1]", ["no variable 'alef'", "did you mean 'aleph'"]),
    ("record listed twice", _edit('"plant.x1", "controller.v"', '"plant.x1", "plant.x1"'), "output.record",
     ["listed twice"]),
    ("record not an array", _edit('record = ["plant.x1", "controller.v"]', 'record = "plant.x1"'), "output.record",
     ["must be an array"]),
    ("unknown analysis key", _edit('e1 = "controller.e1"', 'e2 = "controller.e1"'), "analysis[0].e2",
     ["did you mean 'e1'"]),
    ("analysis of an unknown instance", _edit('e1 = "controller.e1"', 'e1 = "ctrl.e1"'), "analysis[0].e1",
     ["unknown instance 'ctrl'"]),
    ("invalid TOML", _edit("[experiment]", "[experiment"), "", ["not valid TOML"]),
    ("name of wrong type", _edit('name = "mini"', "name = 3"), "name", ["non-empty string"]),
    ("instance name with a dot", _edit("[instances.plant]", '[instances."pl.ant"]'), 'instances.pl.ant',
     ["cannot contain '.'"]),
]


def test_there_are_at_least_30_cases():
    assert len(CASES) >= 30


@pytest.mark.parametrize("label, transform, where, words", CASES, ids=[c[0] for c in CASES])
def test_malformed_scenario(tmp_path, capsys, built_fmus, label, transform, where, words):
    path = tmp_path / "bad.toml"
    path.write_text(transform(BASE))
    out = tmp_path / "run"
    code = main(["run", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, (label, err)
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith("pptc run: error: ") and str(path) in err
    if where:
        assert f": {where}" in err, (where, err)
    for w in words:
        assert w in err, (w, err)
    if "initialization" not in label:
        assert not out.exists()                             # nothing was run, no folder was made


def test_the_base_scenario_is_valid(tmp_path, built_fmus):
    path = tmp_path / "ok.toml"
    path.write_text(BASE)
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "--quiet", "--no-figures"]) == 0
