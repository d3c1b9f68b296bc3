"""Your plant, this controller: plant FMUs from descriptions, controllers of every order, inspect, feedthrough."""

import json
import math
import textwrap

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from pptc.controller import generic_parameters
from pptc.plant import BacklashHysteresis, HystereticPlant, StrictFeedbackModel, load_description, parse_description
from pptc.cli import main
from pptc.oracle import simulate_sampled
from pptc.oracle.cases import Case

H = 1e-3
PLANT4 = textwrap.dedent("""\
    name = "MyPlant4"
    f = ["0", "0.1*sin(x2)", "-a*x3", "0.5*cos(x1) - x4"]
    tau = ["0", "0", "0", "0.1*sin(t)"]
    x0 = [0.01, 0, 0, 0]
    max_substep = 2.5e-4
    [parameters]
    a = 1.5
    [hysteresis]
    iota = 3.0
    """)


@pytest.fixture()
def plant4(tmp_path):
    path = tmp_path / "plant4.toml"
    path.write_text(PLANT4)
    return path


def test_plant_fmu_from_a_description_matches_the_model(plant4, tmp_path):
    assert main(["build", "--plant", str(plant4), "--out", str(tmp_path), "--quiet"]) == 0
    fmu = tmp_path / "MyPlant4.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    deps = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    assert deps == {"x1": [], "x2": [], "x3": [], "x4": [], "y": [], "aleph": ["v"], "error_message": []}
    params = {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}
    assert float(params["a"]) == 1.5 and float(params["iota"]) == 3.0 and float(params["x1_0"]) == 0.01
    n_steps = 1500
    t = H * np.arange(n_steps + 1)
    v = 5 * np.sin(3.0 * t) + 2 * np.sign(np.sin(11.0 * t))
    signal = np.array(list(zip(t, v)), dtype=[("time", np.float64), ("v", np.float64)])
    outputs = ["x1", "x2", "x3", "x4", "aleph"]
    res = simulate_fmu(str(fmu), stop_time=n_steps * H, step_size=H, output_interval=H, input=signal,
                       output=outputs, start_values={"a": 2.0})
    desc = load_description(plant4)
    plant = HystereticPlant(StrictFeedbackModel(desc, {"a": 2.0}), BacklashHysteresis(1.0, 3.0, 0.345), desc.x0)
    ref = [tuple(plant.x) + (plant.aleph_for(v[0]),)]
    for k in range(n_steps):
        plant.set_input(v[k])
        plant.step(k * H, H)
        ref.append(tuple(plant.x) + (plant.aleph,))
    got = np.column_stack([res[o] for o in outputs])
    assert np.max(np.abs(got - np.array(ref))) <= 1e-12


def _chain_scenario(tmp_path, n, stop=0.3, extra="", name=None):
    plant = tmp_path / f"chain{n}.toml"
    f = ", ".join(['"0"'] * (n - 1) + [f'"-x{n}"'])
    plant.write_text(f'name = "{name or f"Chain{n}"}"\nf = [{f}]\nmax_substep = 1e-3\n')
    conns = "".join(f'[[connections]]\nfrom = "plant.x{i}"\nto = "controller.x{i}"\n\n' for i in range(1, n + 1))
    scenario = tmp_path / f"chain{n}-loop.toml"
    scenario.write_text(textwrap.dedent(f"""\
        name = "chain{n}"
        [experiment]
        stop = {stop}
        step = {H}
        [instances.plant]
        fmu = "{plant.name}"
        [instances.controller]
        fmu = "PptcControllerN{n}"
        parameters = {{ yr_amplitude = 0.05 }}
        {extra}
        """) + conns + '[[connections]]\nfrom = "controller.v"\nto = "plant.v"\n')
    return scenario, plant


def _csv(path):
    import csv

    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


@pytest.mark.parametrize("n", range(2, 9))
def test_every_controller_order_builds_validates_and_closes_the_loop(built_fmus, tmp_path, n):
    fmu = built_fmus[f"PptcControllerN{n}"]
    assert validate_fmu(str(fmu)) == []
    scenario, plant = _chain_scenario(tmp_path, n)
    out = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(out), "--quiet", "--no-figures"]) == 0
    got = _csv(out / "results.csv")
    case = Case(load_description(plant), generic_parameters(n).replace(yr_amplitude=0.05))
    ref = simulate_sampled(case, H, 0.3)
    assert ref.status == "ok" and np.max(np.abs(ref.e1)) < 0.5 * 0.35 / 2
    assert np.max(np.abs(got["controller.v"] - ref.v)) <= 1e-9
    assert np.max(np.abs(got["plant.x1"] - ref.x[:, 0])) <= 1e-12


def test_description_is_built_on_demand_and_rebuilt_only_when_changed(built_fmus, tmp_path, capsys):
    scenario, plant = _chain_scenario(tmp_path, 2, stop=0.01, name=f"OnDemand{tmp_path.name[-6:].replace('-', '_')}")
    args = ["run", str(scenario), "--out", str(tmp_path / "r"), "--force", "--no-figures"]
    assert main(args) == 0
    assert "built: " in capsys.readouterr().out
    assert main(args) == 0
    assert "up to date: " in capsys.readouterr().out
    plant.write_text(plant.read_text().replace('"-x2"', '"-2*x2"'))
    assert main(args) == 0
    out = capsys.readouterr().out
    assert [line for line in out.splitlines() if "OnDemand" in line][0].startswith("built: ")


def test_a_bad_description_in_a_scenario_is_one_line(built_fmus, tmp_path, capsys):
    scenario, plant = _chain_scenario(tmp_path, 2, stop=0.01)
    plant.write_text('name = "Chain2"\nf = ["x2", "0"]\n')
    assert main(["run", str(scenario), "--out", str(tmp_path / "r"), "--no-figures", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "instances.plant.fmu" in err and "f[0] (f_1)" in err and "may depend on x1 only" in err and "x1..x1" not in err
    assert not (tmp_path / "r").exists()


def test_build_refuses_what_it_cannot_build(tmp_path, plant4, capsys):
    assert main(["build", "--controller-order", "9", "--out", str(tmp_path)]) == 2
    assert "--controller-order 9: must be in 2..8" in capsys.readouterr().err
    assert main(["build", "--only", "PptcControllerN9", "--out", str(tmp_path)]) == 2
    assert "did you mean" in capsys.readouterr().err
    shadow = tmp_path / "shadow.toml"
    shadow.write_text('name = "PptcControllerN3"\nf = ["0", "0", "0"]\n')
    assert main(["build", "--plant", str(shadow), "--out", str(tmp_path)]) == 2
    assert "name of a built-in FMU" in capsys.readouterr().err
    assert main(["build", "--controller-order", "5", "--out", str(tmp_path), "--quiet"]) == 0
    assert (tmp_path / "PptcControllerN5.fmu").is_file()


def test_inspect_lists_parameters_with_meaning_unit_default(built_fmus, capsys):
    assert main(["inspect", str(built_fmus["PptcControllerN4"]), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    by_name = {v["name"]: v for v in info["variables"]}
    assert by_name["w1"]["causality"] == "parameter" and by_name["w1"]["start"] == "0.3"
    assert "performance function" in by_name["w1"]["description"]
    assert by_name["sigma4"]["unit"] == "1/s" and by_name["x4"]["causality"] == "input"
    assert main(["inspect", "PptcPlantExample2", "--causality", "parameter"]) == 0
    table = capsys.readouterr().out
    rows = table.split("-\n")[-1].splitlines()[:-1]
    assert rows and all(row.split()[1] == "parameter" for row in rows)
    assert any(row.split()[:1] == ["d2"] and row.split()[4] == "0.01" for row in rows)


def test_inspect_any_fmi2_fmu_and_a_description(third_party_fmus, plant4, capsys, tmp_path, monkeypatch):
    assert main(["inspect", str(third_party_fmus["plain_plant"])]) == 0
    table = capsys.readouterr().out
    assert "x1" in table and "input" in table and "(3 variables)" in table
    monkeypatch.setenv("PPTC_FMU_DIR", str(tmp_path))
    assert main(["inspect", str(plant4), "--json"]) == 0
    assert {v["name"] for v in json.loads(capsys.readouterr().out)["variables"]} >= {"a", "x4_0", "aleph"}
    assert main(["inspect", "NoSuchFmu"]) == 2
    assert "no built-in FMU of that name" in capsys.readouterr().err


def _plain_scenario(tmp_path, third_party_fmus, extra=""):
    scenario = tmp_path / "plain.toml"
    scenario.write_text(textwrap.dedent(f"""\
        [experiment]
        stop = 0.2
        step = 1e-3
        [instances.plant]
        fmu = "{third_party_fmus['plain_plant']}"
        {extra}
        [instances.controller]
        fmu = "PptcControllerN2"
        parameters = {{ yr_amplitude = 0.02 }}
        [[connections]]
        from = "plant.x1"
        to = "controller.x1"
        [[connections]]
        from = "plant.x2"
        to = "controller.x2"
        [[connections]]
        from = "controller.v"
        to = "plant.v"
        """))
    return scenario


def test_undeclared_dependencies_are_named_as_the_cause(built_fmus, third_party_fmus, tmp_path, capsys):
    scenario = _plain_scenario(tmp_path, third_party_fmus)
    assert main(["run", str(scenario), "--out", str(tmp_path / "r"), "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "algebraic loop" in err and "declares no output dependencies" in err
    assert "instances.plant.no_feedthrough = true" in err and err.count("\n") == 1
    # Jacobi needs no ordering
    assert main(["run", str(scenario), "--order", "jacobi", "--out", str(tmp_path / "j"), "--quiet",
                 "--no-figures"]) == 0


def test_no_feedthrough_lets_gauss_seidel_order_the_loop(built_fmus, third_party_fmus, tmp_path, capsys):
    for extra in ("no_feedthrough = true", 'no_feedthrough = ["x1", "x2"]'):
        scenario = _plain_scenario(tmp_path, third_party_fmus, extra)
        out = tmp_path / "r"
        assert main(["run", str(scenario), "--out", str(out), "--force", "--quiet", "--no-figures"]) == 0
        got = _csv(out / "results.csv")
        # Gauss-Seidel: v at t_k is computed from x(t_k): the first v already sees x(0) = 0 and yr(0) = 0
        assert got["controller.v"][0] == 0.0 and np.all(np.isfinite(got["controller.v"]))
    scenario = _plain_scenario(tmp_path, third_party_fmus, 'no_feedthrough = ["x3"]')
    assert main(["run", str(scenario), "--out", str(tmp_path / "q"), "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "instances.plant.no_feedthrough[0]" in err and "'x3' is not an output" in err and "did you mean" in err


def test_set_suggests_parameters_only_and_points_to_inspect(built_fmus, capsys):
    from pathlib import Path

    scenario = Path(__file__).resolve().parent.parent / "scenarios" / "example1.toml"
    assert main(["run", str(scenario), "--set", "controller.omega0=0.3", "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "has no parameter 'omega0'" in err and "'omega'" not in err and "--causality parameter" in err
    assert main(["run", str(scenario), "--set", "controller.k_1=3", "--quiet", "--no-figures"]) == 2
    assert "did you mean 'k1'?" in capsys.readouterr().err


def test_a_start_value_on_a_plant_state_is_its_initial_state(built_fmus, tmp_path):
    """x_i is declared initial="exact": setting it before initialization is the same as x_i_0."""
    from pathlib import Path

    scenario = Path(__file__).resolve().parent.parent / "scenarios" / "example2.toml"
    text = scenario.read_text().replace('fmu = "PptcPlantExample2"', 'fmu = "PptcPlantExample2"\nstart = { x1 = 0.05 }')
    started = tmp_path / "started.toml"
    started.write_text(text)
    assert main(["run", str(started), "--stop", "0.5", "--out", str(tmp_path / "a"), "--quiet", "--no-figures"]) == 0
    assert main(["run", str(scenario), "--stop", "0.5", "--set", "plant.x1_0=0.05", "--out", str(tmp_path / "b"),
                 "--quiet", "--no-figures"]) == 0
    a, b = _csv(tmp_path / "a" / "results.csv"), _csv(tmp_path / "b" / "results.csv")
    assert a["plant.x1"][0] == 0.05 and all(np.array_equal(a[k], b[k]) for k in a)


def test_build_into_a_folder_that_cannot_be_made_is_one_line(tmp_path, plant4, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    for args in (["--plant", str(plant4)], ["--controller-order", "4"]):
        assert main(["build", *args, "--out", str(blocker / "sub")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "cannot write the FMUs to" in err and "Traceback" not in err
