"""The traps a new user falls into: an input left unconnected, a wrong
controller order, a table FMU named by name, a table with another separator, a --set mistake, a
raw step reference; figures whose title, legend and labels fit; units on the axes."""

import json
import re
import shutil
import zipfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from mini_scenario import BASE
from pptc.cli import main
from pptc.reference import TableError, read_table_csv

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
FROM_INPUT = BASE.replace("parameters = { m = 3 }", "parameters = { m = 3, yr_from_input = true }")


def _write(tmp_path, text, name="s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _run(tmp_path, scenario, *extra) -> int:
    return main(["run", str(scenario), "--out", str(tmp_path / "out"), "--force", "--quiet", "--no-figures", *extra])


def _summary(tmp_path) -> dict:
    return json.loads((tmp_path / "out" / "summary.json").read_text())


# -- inputs left unconnected, the controller's order -----------------------------------------------
def test_an_input_left_unconnected_warns_at_start_and_in_the_summary(tmp_path, built_fmus, capsys):
    path = _write(tmp_path, FROM_INPUT)         # yr_from_input = true, yr_in connected to nothing
    assert _run(tmp_path, path) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"pptc run: warning: {path}: instances.controller: input yr_in ")
    assert "instances.controller.unconnected" in err[0]
    assert _summary(tmp_path)["warnings"] == [err[0].removeprefix("pptc run: warning: ")]


@pytest.mark.parametrize("text", [
    FROM_INPUT.replace("yr_from_input = true }", "yr_from_input = true }\nunconnected = [\"yr_in\"]"),
    FROM_INPUT.replace("yr_from_input = true }", "yr_from_input = true }\nstart = { yr_in = 0.0 }"),
    FROM_INPUT.replace("yr_from_input = true }", "yr_from_input = true }\nunconnected = true"),
    BASE,                                       # the controller's own sine: yr_in is not read
], ids=["declared", "start-value", "all-declared", "own-sine"])
def test_an_input_declared_given_or_not_read_gives_no_warning(tmp_path, built_fmus, capsys, text):
    assert _run(tmp_path, _write(tmp_path, text)) == 0
    assert capsys.readouterr().err == ""
    assert _summary(tmp_path)["warnings"] == []


def test_the_scenario_as_run_keeps_the_declaration(tmp_path, built_fmus, capsys):
    text = FROM_INPUT.replace("yr_from_input = true }", "yr_from_input = true }\nunconnected = [\"yr_in\"]")
    assert _run(tmp_path, _write(tmp_path, text)) == 0
    again = tmp_path / "again.toml"
    shutil.copy(tmp_path / "out" / "scenario.toml", again)
    assert 'unconnected = ["yr_in"]' in again.read_text()
    assert _run(tmp_path, again) == 0 and capsys.readouterr().err == "" and _summary(tmp_path)["warnings"] == []


@pytest.mark.parametrize("declared, message", [
    ('["yr_inn"]', "instances.controller.unconnected[0]: 'yr_inn' is not an input of controller "
                   "(PptcControllerN2); did you mean 'yr_in'?; its inputs: x1, x2, yr_in"),
    ('["yr_in", "x1"]', "instances.controller.unconnected[1]: controller.x1 is connected (connections[0])"),
])
def test_unconnected_names_inputs_that_are_not_connected(tmp_path, built_fmus, capsys, declared, message):
    path = _write(tmp_path, BASE.replace("parameters = { m = 3 }", f"parameters = {{ m = 3 }}\nunconnected = {declared}"))
    assert _run(tmp_path, path) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{path}: {message}" in err and "Traceback" not in err
    assert not (tmp_path / "out" / "summary.json").exists()


def test_shipped_scenarios_give_no_warning(built_fmus):
    from pptc.fmubuild import BUILTIN_NAMES
    from pptc.config.scenario import load_scenario
    from pptc.runner import prepare_run

    names = sorted(p for p in SCENARIOS.glob("example*.toml"))
    assert len(names) >= 5
    for path in names:
        assert prepare_run(load_scenario(path, BUILTIN_NAMES), log=lambda *_: None).warnings == [], path.name


def _n3_on_example2(fmu="PptcControllerN3"):
    return BASE.replace('fmu = "PptcControllerN2"', f'fmu = "{fmu}"')


def test_a_controller_of_the_wrong_order_is_refused(tmp_path, built_fmus, capsys):
    wanted = ("instances.controller.fmu: PptcControllerN3 is a controller of order 3, but plant plant "
              "(PptcPlantExample2) has 2 states (x1..x2): use PptcControllerN2")
    for fmu in ("PptcControllerN3", str(built_fmus["PptcControllerN3"])):      # by name, by path
        path = _write(tmp_path, _n3_on_example2(fmu))
        assert _run(tmp_path, path) == 2
        err = capsys.readouterr().err
        assert err == f"pptc run: error: {path}: {wanted}\n"


def test_a_controller_on_a_plant_not_the_projects_warns_about_the_state_it_misses(tmp_path, built_fmus,
                                                                                  third_party_fmus, capsys):
    text = _n3_on_example2().replace('fmu = "PptcPlantExample2"\nparameters = { iota = 3.1635 }',
                                     f'fmu = "{third_party_fmus["plain_plant"]}"\nno_feedthrough = true')
    path = _write(tmp_path, text)
    _run(tmp_path, path)
    err = capsys.readouterr().err.splitlines()
    assert [line for line in err if "warning" in line] == [
        f"pptc run: warning: {path}: instances.controller: input x3 is neither connected nor given a start value: "
        f"it stays at 0 all run (connect it, give it in instances.controller.start, or list it in "
        f"instances.controller.unconnected)"]
    assert _summary(tmp_path)["warnings"] == [err[0].removeprefix("pptc run: warning: ")]


# -- a table FMU by its name; the separator of a table ----------------------------------------------
def test_a_table_fmu_is_found_by_name_in_the_fmu_folder(tmp_path, built_fmus, capsys):
    from pptc.fmubuild import fmu_folder

    table = _write(tmp_path, "time,value\n0,0\n1,0.02\n", "traj.csv")
    assert main(["build", "--reference-table", str(table), "--name", "Sys2Traj", "--quiet"]) == 0
    text = FROM_INPUT + '\n[instances.reference]\nfmu = "Sys2Traj"\n\n[[connections]]\nfrom = "reference.yr"\n' \
                        'to = "controller.yr_in"\n'
    path = _write(tmp_path, text)
    assert _run(tmp_path, path) == 0, capsys.readouterr().err
    assert _summary(tmp_path)["fmus"]["reference"] == str(fmu_folder() / "Sys2Traj.fmu")
    assert 'fmu = "Sys2Traj"' in (tmp_path / "out" / "scenario.toml").read_text()      # reruns as written
    capsys.readouterr()
    assert _run(tmp_path, _write(tmp_path, text.replace('"Sys2Traj"', '"Sys2Trajj"'), "typo.toml")) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"typo.toml: instances.reference.fmu: 'Sys2Trajj' is neither a built-in FMU " \
                                   f"nor an FMU in the FMU folder {fmu_folder()}" in err
    assert "did you mean 'Sys2Traj'?" in err


def test_a_name_that_is_no_built_in_fmu_is_looked_up_in_the_fmu_folder_of_its_fmi_version(tmp_path):
    from pptc.fmubuild import BUILTIN_NAMES
    from pptc.config.scenario import load_scenario

    text = BASE.replace('fmu = "PptcControllerN2"', 'fmu = "fmi3/Sys2Traj"')
    (plant, ctrl) = load_scenario(_write(tmp_path, text), BUILTIN_NAMES).instances
    assert (ctrl.named, ctrl.fmi, ctrl.builtin, ctrl.fmu_path) == ("Sys2Traj", 3, None, None)
    assert (plant.named, plant.builtin) == (None, "PptcPlantExample2")


@pytest.mark.parametrize("sep, name", [(";", "';' (semicolon)"), ("\t", "a tab")])
def test_a_table_with_another_separator_names_it(tmp_path, capsys, sep, name):
    path = _write(tmp_path, f"time{sep}value\n0{sep}0\n1{sep}1.5\n", "t.csv")
    with pytest.raises(TableError, match=re.escape(f"the file seems to use {name} as its separator; the separator "
                                                   f"expected is ',' (comma)")):
        read_table_csv(path)
    assert main(["build", "--reference-table", str(path), "--name", "T", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "expected 2 cells (time,value), got 1" in err and name in err


# -- --set mistakes, the prefilter hint -------------------------------------------------------------
@pytest.mark.parametrize("option, message", [
    ("controller.k_1=50", "PptcControllerN2.fmu has no parameter 'k_1'; did you mean 'k1'?"),
    ("controllr.k1=50", "unknown instance 'controllr'; did you mean 'controller'?"),
    ("controller.m=1.5", "controller.m is Integer; 1.5 (float) does not fit"),
    ("controller.e1=1", "controller.e1 is not a parameter"),
])
def test_a_set_mistake_is_reported_as_the_options(tmp_path, built_fmus, capsys, option, message):
    path = _write(tmp_path, BASE)
    assert _run(tmp_path, path, "--set", option) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"pptc run: error: --set {option}: {message}") and err.count("\n") == 1
    assert str(path) not in err


def test_a_value_refused_at_initialization_names_the_set_option_it_came_from(tmp_path, built_fmus, capsys):
    path = _write(tmp_path, BASE)
    assert _run(tmp_path, path, "--set", "plant.Lambda=5") == 2      # iota > Lambda: no declared range holds it
    err = capsys.readouterr().err
    assert err.startswith("pptc run: error: --set plant.Lambda=5 (instances.plant): ") and "iota must be > Lambda" in err
    bad = _write(tmp_path, BASE.replace("iota = 3.1635", "iota = 0.1"), "bad.toml")      # the file's own mistake
    assert _run(tmp_path, bad, "--set", "controller.k1=3") == 2
    err = capsys.readouterr().err
    assert err.startswith(f"pptc run: error: {bad}: instances.plant: ") and "iota must be > Lambda" in err


@pytest.mark.xdist_group("example2")
def test_a_raw_square_that_breaks_the_funnel_hints_at_the_prefilter(tmp_path, built_fmus, capsys):
    assert main(["run", str(SCENARIOS / "example2-square.toml"), "--out", str(tmp_path / "out"), "--force",
                 "--no-figures", "--stop", "7", "--set", "reference.wn=0"]) == 3
    hint = ("hint: reference (PptcReference) gives a raw square wave (wn = 0): each jump of y_r is a jump of e1 "
            "that the band cannot take; smooth it with the prefilter, e.g. --set reference.wn=2")
    out = capsys.readouterr().out.splitlines()
    head = next(i for i, line in enumerate(out) if line.startswith("pptc run example2-square: bound_violated"))
    assert "prescribed performance bound violated at t = 6.284 s" in out[head + 1]
    assert out[head + 2].startswith(f"  {hint}")                        # a line of its own, after the message
    assert f"; {hint}" in _summary(tmp_path)["message"]
    # a violation without a jumping reference: no hint
    assert _run(tmp_path, SCENARIOS / "example2.toml", "--step", "0.01", "--stop", "40") == 3
    assert "hint" not in _summary(tmp_path)["message"]


def test_the_dataframe_prints_v_at_t_0_as_0_and_keeps_the_values(built_fmus):
    pytest.importorskip("pandas")
    import pptc

    r = pptc.run(SCENARIOS / "example2.toml", stop=0.005)
    assert np.signbit(r["controller.v"][0]) and r["controller.v"][0] == 0      # v(0) = -0.0, as results.csv has it
    df = r.to_dataframe()
    assert "-0.000000" not in df.to_string() and not np.signbit(df["controller.v"].iloc[0])
    for name in r.names:
        assert np.array_equal(df[name].to_numpy(), r[name]), name


# -- figures whose parts fit ------------------------------------------------------------------------
@pytest.fixture
def drawn(monkeypatch):
    """The figures write_figures makes, kept (matplotlib's own objects, as handed to it)."""
    from pptc.figures import mpl

    figures, real = [], mpl.subplots

    def spy(*args, **kwargs):
        fig, axes = real(*args, **kwargs)
        figures.append(fig)
        return fig, axes
    monkeypatch.setattr(mpl, "subplots", spy)
    return figures


def _loop_columns(n=2001, aleph_scale=1.0):
    t = np.linspace(0.0, 10.0, n)
    omega = 0.3 * np.exp(-t) + 0.05
    v = 5.0 * np.sin(3.0 * t)
    return {"time": t, "p.y": np.sin(t), "c.yr": np.sin(t) + 0.01, "c.e1": 0.4 * omega * np.sin(7 * t),
            "c.lo": -omega / 2, "c.hi": omega / 2, "c.v": v, "p.aleph": aleph_scale * np.tanh(v)}


LOOP = SimpleNamespace(label="MTN", signals={"y": "p.y", "yr": "c.yr", "e1": "c.e1", "band_lower": "c.lo",
                                             "band_upper": "c.hi", "v": "c.v", "aleph": "p.aleph"})


def _renderer(fig):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    return FigureCanvasAgg(fig).get_renderer()


def _title(ax):
    from matplotlib.text import Text

    return next(c for c in ax.get_children() if isinstance(c, Text) and c.get_text() == ax.get_title(loc="left"))


def test_on_a_violated_run_title_and_legend_do_not_overlap(tmp_path, drawn):
    from pptc.figures.run_figures import write_figures

    written = write_figures(tmp_path, _loop_columns(), [LOOP], violation_time=9.87654, units={})
    assert {p.name for p in written} >= {"error_funnel.png", "tracking.png"}
    checked = 0
    for fig in drawn:
        ax = fig.axes[0]
        if ax.get_legend() is None:
            continue
        renderer = _renderer(fig)
        title, legend = _title(ax).get_window_extent(renderer), ax.get_legend().get_window_extent(renderer)
        assert title.x1 <= legend.x0 or title.y0 >= legend.y1, ax.get_title(loc="left")
        assert title.y1 <= fig.bbox.height and legend.y1 <= fig.bbox.height
        checked += 1
    assert checked == 2


def test_the_hysteresis_loops_y_label_stays_inside_with_wide_tick_labels(tmp_path, drawn):
    from pptc.figures.run_figures import write_figures

    write_figures(tmp_path, _loop_columns(aleph_scale=250000.0), [LOOP], units={}, only=["hysteresis_loop"])
    (fig,) = drawn
    box = fig.axes[0].yaxis.get_tightbbox(_renderer(fig))
    assert box.x0 >= 0 and fig.axes[0].get_ylabel() == "output aleph"


# -- units on the axes, from the FMU's model description --------------------------------------------
def _with_units(src: Path, dest: Path) -> Path:
    """The plant FMU with x1 in rad (through a declaredType) and x2 without a unit."""
    with zipfile.ZipFile(src) as z:
        members = {i.filename: z.read(i) for i in z.infolist()}
    xml = members["modelDescription.xml"].decode()
    xml = xml.replace("<UnitDefinitions>", '<UnitDefinitions>\n    <Unit name="rad"><BaseUnit rad="1"/></Unit>', 1)
    xml = xml.replace("</UnitDefinitions>", '</UnitDefinitions>\n  <TypeDefinitions>\n    <SimpleType name="Angle">'
                                            '<Real unit="rad"/></SimpleType>\n  </TypeDefinitions>', 1)

    def variable(name, change):
        nonlocal xml
        block = re.search(rf'<ScalarVariable name="{name}".*?</ScalarVariable>', xml, re.S).group(0)
        xml = xml.replace(block, change(block), 1)
    variable("x1", lambda b: b.replace('unit="1"', 'declaredType="Angle"'))
    variable("x2", lambda b: b.replace(' unit="1"', ""))
    members["modelDescription.xml"] = xml.encode()
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return dest


def test_axes_carry_the_unit_the_fmu_declares_and_none_where_it_declares_none(tmp_path, built_fmus, drawn):
    fmu = _with_units(built_fmus["PptcPlantExample2"], tmp_path / "Plant.fmu")
    text = BASE.replace('fmu = "PptcPlantExample2"', f'fmu = "{fmu}"').replace(
        'v = "controller.v"', 'v = "controller.v"\ny = "plant.x1"\nstates = ["plant.x1", "plant.x2"]')
    assert _run(tmp_path, _write(tmp_path, text)) == 0
    units = json.loads((tmp_path / "out" / "provenance.json").read_text())["units"]
    assert units["plant.x1"] == "rad" and "plant.x2" not in units and units["controller.e1"] == "1"
    assert main(["plot", str(tmp_path / "out"), "--only", "states,tracking,error_funnel"]) == 0
    labels = [[ax.get_ylabel() for ax in fig.axes] for fig in drawn]
    # e1, dimensionless in the generic controller, is drawn in the unit of y (x1): pptc.figures.run_figures.plant_units
    assert labels == [["output y, reference $y_r$ (rad)"], ["tracking error $e_1$ (rad)"],
                      ["$x_1$ (rad)", "$x_2$"]]          # tracking, error_funnel, states: in the order drawn


def _fmi3_with_units(src: Path, dest: Path) -> Path:
    """An FMI 3.0 controller with e1 in rad (through a declaredType) and v without a unit."""
    with zipfile.ZipFile(src) as z:
        members = {i.filename: z.read(i) for i in z.infolist()}
    xml = members["modelDescription.xml"].decode()
    xml = xml.replace("</UnitDefinitions>", '</UnitDefinitions>\n\t<TypeDefinitions>\n\t\t<Float64Type name="Angle" '
                                            'unit="rad"/>\n\t</TypeDefinitions>', 1)
    for name, change in (("e1", lambda e: e.replace('unit="1"', 'declaredType="Angle"')),
                         ("v", lambda e: e.replace(' unit="1"', ""))):
        element = re.search(rf'<Float64 name="{name}" [^>]*/>', xml).group(0)
        xml = xml.replace(element, change(element), 1)
    members["modelDescription.xml"] = xml.encode()
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return dest


def test_fmi3_axes_carry_the_declared_unit_too(tmp_path, built_fmus, drawn):
    from pptc.fmubuild import build_all

    (built,) = build_all(tmp_path / "built", names=["PptcControllerN2"], fmi=3, log=lambda *_: None)
    fmu = _fmi3_with_units(built, tmp_path / "Controller3.fmu")
    text = BASE.replace('fmu = "PptcControllerN2"', f'fmu = "{fmu}"').replace(
        'v = "controller.v"', 'v = "controller.v"\naleph = "plant.aleph"')
    assert _run(tmp_path, _write(tmp_path, text)) == 0
    units = json.loads((tmp_path / "out" / "provenance.json").read_text())["units"]
    assert units["controller.e1"] == "rad" and "controller.v" not in units
    assert main(["plot", str(tmp_path / "out"), "--only", "error_funnel,v_aleph"]) == 0
    labels = [[ax.get_ylabel() for ax in fig.axes] for fig in drawn]
    assert labels == [["tracking error $e_1$ (rad)"], ["aleph (dimensionless)", "$v$"]]
